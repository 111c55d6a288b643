"""The one error type the CLI and the stages turn into a one-line message and a non-zero exit."""


class DpwaError(Exception):
    """Bad input or a missing prerequisite; the message names the file, key or id that is wrong."""


def exit_on_error(main):
    """Wrap a stage entry point: a DpwaError becomes ``error: <message>`` on stderr and exit 1."""
    import functools
    import sys

    @functools.wraps(main)
    def wrapper(*args, **kwargs):
        try:
            return main(*args, **kwargs)
        except DpwaError as exc:
            print(f"error: {exc}", file=sys.stderr)
            raise SystemExit(1) from None

    return wrapper
