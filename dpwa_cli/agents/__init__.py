"""RL agents for any env with MultiBinary(n) observations and Discrete(k) actions.

One readable file per algorithm: ``dqn`` (DQN, WDQN, WDQN-keep), ``ppo`` (PPO; GAIL, AIRL and
`supervised` plug in), ``supervised`` (behaviour cloning, the PPO warm start), ``adversarial``
(GAIL/AIRL discriminators). Shared pieces: ``buffers`` (replay, human transitions),
``evaluation`` (goal seeds, episode stream, evaluation loop), ``checkpoint`` (run files, resume),
``networks`` (MLPs). ``registry`` names the paper's agent x reward pairs and runs one seed.
``system_agent`` (re-exported: ``load``, ``load_rule``, ``SystemAgent``) talks to a trained policy,
the warm start or the rule system at the act level: ``load(path_or_name, root=None, world=None)``
works from any directory and imports neither gymnasium nor the training modules.
"""

from __future__ import annotations

from typing import Any

__all__ = ["SystemAgent", "load", "load_rule"]


def __getattr__(name: str) -> Any:
    """``dpwa_cli.agents.load`` / ``SystemAgent`` / ``load_rule`` (imported on first use, so the
    training modules do not pull in the simulator)."""
    if name in __all__:
        from dpwa_cli.agents import system_agent

        return getattr(system_agent, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
