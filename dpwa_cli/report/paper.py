"""Numbers and claims the paper reports (Table 1 and the text of §5), keyed by our pair names.

They appear only in their own, labelled "paper" columns of ``reports/results.md``.
"""

from __future__ import annotations

# Table 1: DQN family, 500k frames, 8 seeds, best checkpoint evaluated: (success, average turn).
# The paper does not define "average turn" (system turns only, or user + system); see tables.py.
TABLE1: dict[str, tuple[float, float]] = {
    "wdqn-keep-human": (0.741, 19.144),
    "wdqn-keep-gan-ae": (0.879, 15.118),
    "wdqn-human": (0.906, 13.580),
    "wdqn-gan-ae": (0.911, 13.298),
    "wdqn-gan-vae": (0.937, 12.260),
    "dqn-human": (0.870, 14.960),
    "dqn-gan-ae": (0.953, 12.300),
    "dqn-gan-vae": (0.985, 11.040),
}

# PPO family, approximate success rates read from the text of §5.2 (no table in the paper).
PPO_TEXT: dict[str, str] = {
    "supervised-warmup": "≈ 0.33",
    "ppo-human": "≈ 0.87",
    "ppo-gan-vae": "> PPO(Human)",
    "gail-adv": "≈ 0.81",
    "airl-adv": "≈ 0.81",
    "supervised-tf": "above GAIL/AIRL",
}

# Transfer study (§5.3, Fig. 4): qualitative claims only, keyed by the transfer run's pair.
TRANSFER_TEXT: dict[str, str] = {
    "dqn-human": "below DQN_new(NoHotel)",
    "dqn-gan-vae": "above DQN_new(NoHotel)",
    "dqn-gan-vae-nohotel": "above DQN(Human)",
    "dqn-gan-vae-full-factored": "above DQN_new(NoHotel)",
}

# Mean r_GAN-VAE reward model output on human validation dialogues (§5.1, Fig. 2).
HUMAN_VAL_D = 0.74
