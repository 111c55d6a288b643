"""Simulation: agenda user, rule system policy, dialogue sessions and the Gymnasium env.

Importing this package registers ``gymnasium.make("dpwa/MultiWOZ-v0", ...)``
(:class:`dpwa_cli.sim.env.MultiWozEnv`; the env module itself loads on ``make``).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

ENV_ID = "dpwa/MultiWOZ-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="dpwa_cli.sim.env:MultiWozEnv")
