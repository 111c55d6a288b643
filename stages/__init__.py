"""The DVC stages' entry points (``python -m stages.<stage>``; nothing imports this package).

A DpwaError raised while a stage script imports (a malformed ``pairs.yaml`` row, read when the
layout or the agent registry is first imported) reaches no ``exit_on_error``; this hook makes it
the same one line and exit status 1 as one raised while the stage runs, not a traceback.
"""

import sys

from dpwa_cli.errors import DpwaError


def _one_line(kind, exc, tb) -> None:
    if issubclass(kind, DpwaError):
        print(f"error: {exc}", file=sys.stderr)
    else:
        sys.__excepthook__(kind, exc, tb)


sys.excepthook = _one_line
