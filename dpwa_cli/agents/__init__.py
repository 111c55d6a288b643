"""RL agents for any env with MultiBinary(n) observations and Discrete(k) actions.

One readable file per algorithm: ``dqn`` (DQN, WDQN, WDQN-keep), ``ppo`` (PPO; GAIL, AIRL and
`supervised` plug in), ``supervised`` (behaviour cloning, the PPO warm start), ``adversarial``
(GAIL/AIRL discriminators). Shared pieces: ``buffers`` (replay, human transitions),
``evaluation`` (goal seeds, episode stream, evaluation loop), ``checkpoint`` (run files, resume),
``networks`` (MLPs). ``registry`` names the paper's agent x reward pairs and runs one seed.
"""
