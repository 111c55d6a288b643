"""Learned rewards: state autoencoders (``autoencoder``), GAN reward training (``gan``), the frozen
reward the agents call (``model.RewardModel``) and the Parquet pair reader (``data``)."""
