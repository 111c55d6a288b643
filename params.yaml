# dpwa pipeline parameters. Every stage lists in dvc.yaml only the keys it reads.
base:
  seed: 0

data:
  source: mirror            # mirror (copy from mirror_dir) | url (download, pinned commits)
  mirror_dir: ../shared/multiwoz   # relative to this file; env DPWA_MIRROR overrides
  split_map: paper          # paper: train/val/test files; mirror: train on val, validate on test
  split_maps:
    paper: {train: train.json.zip, val: val.json.zip, test: test.json.zip}
    mirror: {train: val.json.zip, val: test.json.zip, test: test.json.zip}

vocab:
  size: 300                 # number of composite actions
  recipe: reference         # reference: 4 general + 136 single-slot + frequent composites; frequency
  counts: train             # train: count the training split; da_slot_cnt: ConvLab's da_slot_cnt.json

autoencoder:                # VAE (gan-vae) and plain AE (gan-ae) state embeddings, paper §4.2
  hidden: 98
  latent: 64
  lr: 1.0e-3
  epochs: 40
  batch_size: 64
  l2: 1.0e-6

reward:                     # GAN reward pre-training with the auxiliary generator, paper §3
  noise_dim: 128
  gen_hidden: 128
  gen_action_hidden: 96
  gen_state_hidden: 100
  disc_state_proj: 32
  disc_action_proj: 100
  disc_hidden: 32
  dropout: 0.3
  lr: 5.0e-4
  optimizer: adam
  epochs: 40
  batch_size: 64
  d_steps: 3                # D updates per G update
  tau: 0.8                  # Gumbel-softmax temperature
  history_size: 10000       # generated pairs kept as negatives (random replacement)
  neg_generated: 0.15       # share of each D batch's negatives from the generator
  neg_swapped: 0.7          # ... from real states with a different action
  neg_history: 0.15         # ... from the history buffer
  g_loss: nonsaturating     # nonsaturating (-E log D(G(z))) | paper (E log(1 - D(G(z))))
  wgan: false
  wgan_clip: 0.03
  n_eval_generated: 5000
  report_domains: [hotel]
