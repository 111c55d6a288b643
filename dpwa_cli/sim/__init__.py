"""Simulation: agenda user, rule system policy, dialogue sessions and the Gymnasium env.

``gymnasium.make("dpwa/MultiWOZ-v0", ...)`` (:class:`dpwa_cli.sim.env.MultiWozEnv`) is registered
by importing :mod:`dpwa_cli.sim.env`, or this package once gymnasium is imported; importing the
simulator alone does not import gymnasium (the act-level agent API runs without it).
"""

from __future__ import annotations

import sys

ENV_ID = "dpwa/MultiWOZ-v0"


def register_env() -> None:
    """Register :data:`ENV_ID` with gymnasium (idempotent)."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point="dpwa_cli.sim.env:MultiWozEnv",
                 vector_entry_point="dpwa_cli.sim.vector:make_vector_env")


if "gymnasium" in sys.modules:
    register_env()
