"""Play an external act-level system agent inside dpwa's simulator.

An *agent* is any object with ``reset()`` (start of a dialogue) and ``respond(user_act) ->
system_act``, acts as ConvLab dicts (``{"Hotel-Inform": [["Area", "east"]]}``): the interface
the judges in ``../shared/peer`` take. :func:`play` runs it against a
:class:`~dpwa_cli.sim.session.DialogueSession`, so the same agent can be scored by dpwa's own
user and evaluator (or a world's) and by the judges, and the two compared dialogue by dialogue.
"""

from __future__ import annotations

import importlib
import random
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol

from dpwa_cli.errors import DpwaError
from dpwa_cli.sim.session import DialogueSession, aggregate, derive_seed


class ActAgent(Protocol):
    """What :func:`play` needs of an agent."""

    def reset(self) -> None: ...

    def respond(self, user_act: dict) -> Any: ...


def load_factory(spec: str, agent_path: str | Path | None = None) -> Callable[[], Any]:
    """The factory named by ``spec`` = ``"MODULE:FACTORY"``; ``agent_path`` goes first on sys.path.

    Raises a one-line DpwaError for a malformed spec, a module that cannot be imported, or a
    module without a callable ``FACTORY``.
    """
    if not isinstance(spec, str):
        raise DpwaError(f"agent: expected MODULE:FACTORY, got {spec!r}")
    module_name, sep, factory_name = spec.partition(":")
    if not sep or not module_name or not factory_name or ":" in factory_name:
        raise DpwaError(f"agent: expected MODULE:FACTORY, got {spec!r}")
    if agent_path is not None:
        path = str(Path(agent_path).resolve())
        if not Path(path).is_dir():
            raise DpwaError(f"agent path: expected a directory, got {str(agent_path)!r}")
        if path not in sys.path:
            sys.path.insert(0, path)
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        where = f" (on {agent_path})" if agent_path is not None else ""
        raise DpwaError(f"agent {spec}: cannot import module {module_name!r}{where}: "
                        f"{exc}".replace("\n", " ")) from None
    factory = getattr(module, factory_name, None)
    if not callable(factory):
        raise DpwaError(f"agent {spec}: module {module_name!r} has no callable {factory_name!r}")
    return factory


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
                 reseed: bool = True):
    """One dialogue of ``agent`` in ``session`` (episode ``seed``); its EpisodeMetrics.

    The loop is the judges': the user opens, the agent answers each user act, and the agent is
    not asked to answer the user's closing act. Acts are copied at the boundary. With ``reseed``
    the global RNGs are seeded from ``derive_seed(seed, "agent")`` first (:func:`seed_globals`).
    """
    if reseed:
        seed_globals(derive_seed(seed, "agent"))
    session.reset(seed)
    agent.reset()
    while not session.done:
        system_act = agent.respond(_copy_act(session.last_user_act))
        session.step_act(_copy_act(system_act))
    return session.metrics()


def play(agent: ActAgent, session: DialogueSession, seeds: Sequence[int], *,
         per_dialogue: bool = False, reseed: bool = True) -> dict:
    """Mean metrics (:func:`~dpwa_cli.sim.session.aggregate`) of ``agent`` over ``seeds``.

    With ``per_dialogue`` the result also has ``"per_dialogue"``: one dict per seed (the seed
    and its :class:`~dpwa_cli.sim.session.EpisodeMetrics` fields), in seed order.
    """
    episodes = []
    rows = []
    for seed in seeds:
        m = play_episode(agent, session, seed, reseed=reseed)
        episodes.append(m)
        if per_dialogue:
            rows.append({"seed": seed, **m.as_dict()})
    out = aggregate(episodes)
    if per_dialogue:
        out["per_dialogue"] = rows
    return out


__all__ = ["ActAgent", "load_factory", "play", "play_episode", "seed_globals"]
