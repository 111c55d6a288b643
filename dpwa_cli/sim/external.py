"""Play an external act-level system agent inside dpwa's simulator.

An *agent* is any object with ``reset()`` (start of a dialogue) and ``respond(user_act) ->
system_act``, acts as ConvLab dicts (``{"Hotel-Inform": [["Area", "east"]]}``): the interface
the judges in ``../shared/peer`` take. :func:`play` runs it against a
:class:`~dpwa_cli.sim.session.DialogueSession`, so the same agent can be scored by dpwa's own
user and evaluator (or a world's) and by the judges, and the two compared dialogue by dialogue.

An agent's faults are the agent's, reported as one-line DpwaErrors naming what went wrong: a
factory that cannot be imported, is not callable, raises, or returns no agent (:func:`make_agent`);
a ``reset``/``respond`` that raises or, with a ``turn_timeout``, does not answer in time (naming
the dialogue, the turn and the user act). A ``respond`` that *returns* something that is not a
well-formed system act is not an error: the session counts it as malformed (the ``malformed``
metric) and plays the empty act, as it does for the learned policies.
"""

from __future__ import annotations

import importlib
import random
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, Protocol

from dpwa_cli.errors import DpwaError, shown
from dpwa_cli.sim.session import DialogueSession, EpisodeMetrics, RunningMetrics, derive_seed
from dpwa_cli.sim.timed import CallTimeout, TimedCaller

AgentPaths = str | Path | Sequence[str | Path] | None


class ActAgent(Protocol):
    """What :func:`play` needs of an agent."""

    def reset(self) -> None: ...

    def respond(self, user_act: dict) -> Any: ...


def load_factory(spec: str, agent_path: AgentPaths = None) -> Callable[[], Any]:
    """The factory named by ``spec`` = ``"MODULE:FACTORY"``; ``agent_path`` (a directory, or
    several: all of them, in order) goes first on sys.path.

    Raises a one-line DpwaError for a malformed spec, a module that cannot be imported (or fails
    while importing), or a module without a callable ``FACTORY``.
    """
    if not isinstance(spec, str):
        raise DpwaError(f"agent: expected MODULE:FACTORY, got {shown(spec)}")
    module_name, sep, factory_name = spec.partition(":")
    if not sep or not module_name or not factory_name or ":" in factory_name:
        raise DpwaError(f"agent: expected MODULE:FACTORY, got {shown(spec)}")
    paths = _add_paths(agent_path)
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # noqa: BLE001  (an agent module's own failure, e.g. a SyntaxError)
        where = f" (on {', '.join(paths)})" if paths else ""
        verb = "cannot import" if isinstance(exc, ImportError) else "error importing"
        raise DpwaError(f"agent {spec}: {verb} module {module_name!r}{where}: "
                        f"{_brief(exc, ImportError)}") from None
    factory = getattr(module, factory_name, None)
    if not callable(factory):
        raise DpwaError(f"agent {spec}: module {module_name!r} has no callable {factory_name!r}")
    return factory


def _add_paths(agent_path: AgentPaths) -> list[str]:
    """Put every directory of ``agent_path`` first on sys.path, the first given first."""
    if agent_path is None:
        return []
    given = [agent_path] if isinstance(agent_path, (str, Path)) else list(agent_path)
    paths = []
    for entry in given:
        path = Path(entry).resolve()
        if not path.is_dir():
            raise DpwaError(f"agent path: expected a directory, got {shown(str(entry))}")
        paths.append(str(path))
    for path in reversed(paths):
        if path in sys.path:
            sys.path.remove(path)
        sys.path.insert(0, path)
    return paths


def make_agent(spec: str, agent_path: AgentPaths = None) -> ActAgent:
    """The agent ``spec``'s factory (:func:`load_factory`) builds; a one-line DpwaError naming the
    factory if it raises or returns an object without callable ``reset`` and ``respond``."""
    factory = load_factory(spec, agent_path)
    try:
        agent = factory()
    except (Exception, SystemExit) as exc:
        raise DpwaError(f"agent {spec}: the factory raised {_brief(exc)}") from None
    missing = [m for m in ("reset", "respond") if not callable(getattr(agent, m, None))]
    if missing:
        value = f" {shown(agent)}" if type(agent).__module__ == "builtins" else ""
        raise DpwaError(f"agent {spec}: the factory returned {type(agent).__name__}{value}, "
                        f"without {' or '.join(m + '()' for m in missing)}; "
                        "expected an object with reset() and respond(user_act) -> system_act")
    return agent


def _brief(exc: BaseException, omit: type | None = None) -> str:
    """``Type: message`` of an exception on one line, cut (``omit``: a type not to name)."""
    text = " ".join(str(exc).split())
    text = text if len(text) <= 160 else text[:160] + "…"
    name = type(exc).__name__
    return text if omit is not None and isinstance(exc, omit) and text else f"{name}: {text}"


def _copy_act(act: Any) -> Any:
    """A copy of a dict act deep enough that neither side can change the other's lists."""
    if not isinstance(act, dict):
        return act
    return {k: [list(p) if isinstance(p, (list, tuple)) else p for p in v]
            if isinstance(v, (list, tuple)) else v for k, v in act.items()}


def seed_globals(seed: int) -> None:
    """Seed Python's and numpy's global RNGs, as the judges do before each dialogue, so agents
    drawing from them (the peer rule systems do) repeat."""
    import numpy as np

    random.seed(seed)
    np.random.seed(seed % 2**32)


def play_episode(agent: ActAgent, session: DialogueSession, seed: int, *,
                 reseed: bool = True, turn_timeout: float | None = None,
                 name: str = "agent"):
    """One dialogue of ``agent`` in ``session`` (episode ``seed``); its EpisodeMetrics.

    The loop is the judges': the user opens, the agent answers each user act, and the agent is
    not asked to answer the user's closing act. Acts are copied at the boundary. With ``reseed``
    the global RNGs are seeded from ``derive_seed(seed, "agent")`` first (:func:`seed_globals`).
    With ``turn_timeout`` (seconds) each ``reset``/``respond`` call has that long to return. An
    agent call that raises or times out is a one-line DpwaError naming ``name``, the dialogue,
    the turn and the user act.
    """
    caller = TimedCaller(turn_timeout) if turn_timeout else None
    try:
        return _play(agent, session, seed, reseed, caller, name, f"the dialogue of seed {seed}")
    finally:
        if caller is not None:
            caller.close()


def _play(agent, session, seed, reseed, caller, name, where):
    if reseed:
        seed_globals(derive_seed(seed, "agent"))
    session.reset(seed)
    _call(caller, agent.reset, (), lambda: f"{name}: reset() in {where}")
    turn = 0
    while not session.done:
        turn += 1
        user_act = session.last_user_act
        system_act = _call(caller, agent.respond, (_copy_act(user_act),),
                           lambda t=turn, u=user_act: f"{name}: respond() in {where}, turn "
                                                      f"{t}, user act {shown(u)}")
        try:
            system_act = _copy_act(system_act)
        except Exception:  # noqa: BLE001  (an odd object: malformed, as any non-act)
            system_act = None
        session.step_act(system_act)
    return session.metrics()


def _call(caller: TimedCaller | None, fn, args: tuple, what: Callable[[], str]):
    """``fn(*args)`` (under ``caller``'s time limit); its failure a DpwaError saying ``what()``."""
    try:
        return caller(fn, *args) if caller is not None else fn(*args)
    except CallTimeout as exc:
        raise DpwaError(f"{what()}: {exc} (the turn timeout); the agent hangs or is too slow") \
            from None
    except (Exception, SystemExit) as exc:
        raise DpwaError(f"{what()}: raised {_brief(exc)}") from None


def play(agent: ActAgent, session: DialogueSession, seeds: Iterable[int], *,
         per_dialogue: bool = False, reseed: bool = True, turn_timeout: float | None = None,
         name: str = "agent") -> dict:
    """Mean metrics (:func:`~dpwa_cli.sim.session.aggregate`) of ``agent`` over ``seeds``
    (``turn_timeout`` and ``name`` as in :func:`play_episode`; dialogues named by index).

    With ``per_dialogue`` the result also has ``"per_dialogue"``: one dict per seed (the seed
    and its :class:`~dpwa_cli.sim.session.EpisodeMetrics` fields), in seed order.
    """
    running, rows = RunningMetrics(), []
    for seed, m in play_each(agent, session, seeds, reseed=reseed, turn_timeout=turn_timeout,
                             name=name):
        running.add(m)
        if per_dialogue:
            rows.append({"seed": seed, **m.as_dict()})
    out = running.result()
    if per_dialogue:
        out["per_dialogue"] = rows
    return out


def play_each(agent: ActAgent, session: DialogueSession, seeds: Iterable[int], *,
              reseed: bool = True, turn_timeout: float | None = None,
              name: str = "agent") -> Iterator[tuple[int, EpisodeMetrics]]:
    """``(seed, metrics)`` of each dialogue of ``agent`` over ``seeds``, as each ends (one
    timed caller for the whole run; :func:`play`'s dialogues): a run of any length in constant
    memory."""
    caller = TimedCaller(turn_timeout) if turn_timeout else None
    try:
        for index, seed in enumerate(seeds):
            yield seed, _play(agent, session, seed, reseed, caller, name,
                              f"dialogue {index} (seed {seed})")
    finally:
        if caller is not None:
            caller.close()


__all__ = ["ActAgent", "load_factory", "make_agent", "play", "play_each", "play_episode",
           "seed_globals"]
