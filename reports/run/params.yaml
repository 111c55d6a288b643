# dpwa pipeline parameters. Every stage lists in dvc.yaml only the keys it reads.
base:
  seed: 0
  profile: paper-mix        # a label recorded in results (paper | quick | ...); budgets are below

data:
  source: mirror            # mirror (copy from mirror_dir) | url (download, pinned commits)
  mirror_dir: ../shared/multiwoz   # relative to this file; env DPWA_MIRROR overrides
  split_map: mirror         # paper: train/val/test files; mirror: train on val, validate on test
  split_maps:
    paper: {train: train.json.zip, val: val.json.zip, test: test.json.zip}
    mirror: {train: val.json.zip, val: test.json.zip, test: test.json.zip}

vocab:
  size: 300                 # number of composite actions
  recipe: reference         # reference: 4 general + 136 single-slot + frequent composites; frequency
  counts: da_slot_cnt       # da_slot_cnt: ConvLab's counts over the 8,434 training dialogues (the paper's vocabulary) | train: count the training split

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
  neg_generated: 0.5        # share of each D batch's negatives from the generator (the paper's
                            #   "main source"); the history buffer adds generator pairs too
  neg_swapped: 0.25         # ... from real states with a different action (an option: the former
                            #   0.7 was tuned on the human-vs-swapped AUC it is scored by)
  neg_history: 0.25         # ... from the history buffer (the reference code's 1 in 4)
  g_loss: nonsaturating     # nonsaturating (-E log D(G(z))) | paper (E log(1 - D(G(z))))
  wgan: false
  wgan_clip: 0.03
  n_eval_generated: 5000
  report_domains:
  - hotel

pretrain:                   # supervised warm start (PPO family) + GAIL/AIRL discriminators
  policy:
    hidden: 100
    lr: 1.0e-3
    batch_size: 64
    epochs: 30
    patience: 10
    max_grad_norm: 5.0
  eval_dialogues: 100

goals:
  model: world              # world (each world's own: paper -> convlab1, convlab2 -> convlab2) | convlab1 | convlab2 | corpus

train:                      # budget and fan-out shared by every agent x reward pair
  world: paper              # the simulated world pairs train in: paper (the paper's ConvLab-1 code) | convlab2
  seeds: 8                  # a count (seeds 0..n-1) or a list
  frames: 500000            # environment frames (system turns) per seed
  eval_every: 5000          # frames between learning-curve evaluations (best checkpoint kept)
  eval_episodes: 100        # dialogues per learning-curve evaluation (fixed goals)
  success_criterion: success   # r_Human pays +2T on: success (strict) | complete (user satisfied)
  monitor_reward: gan-vae-full # reward model whose mean D is logged on evaluation dialogues (Fig. 2)

execution:                  # how the seeds of a stage run, never what they compute: no stage
                            #   depends on this group, so changing it re-runs nothing
  workers: 2                # local processes (executor: local)
  executor: local           # local | submitit (SLURM job arrays)

transfer:                   # paper §5.3: transfer-* pairs train and evaluate on goals of these domains
  domains:
  - hotel
  frames: 100000            # frames per seed for the transfer pairs (null: train.frames)

evaluate:
  dialogues: 1000           # fresh simulated dialogues per seed (goals unseen in training)
  worlds:                   # every policy is scored in each (train.world first)

  - paper
  - convlab2
dqn:                        # DQN / WDQN / WDQN-keep (ConvLab rule_dqn settings)
  hidden: 100
  lr: 1.0e-3
  lr_decay_step: 1000
  lr_decay: 0.999
  gamma: 0.9
  batch_size: 16
  replay_size: 50000
  epsilon_start: 0.1
  epsilon_end: 0.01
  train_every: 200
  train_start: 32
  train_iterations: 500
  target_update_every: 300
  loss: mse
  expert_share: 0.5         # WDQN: share of each batch from human transitions at the start ...
  expert_decay_frames: 50000  # ... decaying to 0 by this frame (WDQN-keep keeps the share)
  expert_source: corpus     # the expert memory: corpus (the train table's human turns, the paper's
                            #   text) | rule (rule-policy episodes in train.world, the paper's code)
  rule_episodes: 1000       # episodes of the rule policy in the expert memory (the paper code's 1000)
  expert_batching: mixed    # mixed (each transition from the expert memory with the share's
                            #   probability) | separate (whole expert and own batches, the paper
                            #   code's: one of each per step, 1:1 at share 0.5)
  human_turn_reward: -1.0
  human_final_reward: 80.0

paper_code:                 # the paper code's reading of WDQN (docs/paper-code.md §6.4): the
                            #   wdqn-rule and wdqn-keep-rule pairs (expert_source: rule); its keys
                            #   overlay the dqn group's
  frames: 100000            # frames per seed of those pairs (null: train.frames, the paper's budget)
  expert_batching: separate # the paper code's batching: an expert batch and an own batch per step
  target_update_every: 1000 # the paper code's rule_wdqn target period (its rule_dqn: 300)

ppo:                        # PPO (ConvLab rule_ppo settings); gail/airl/supervised override below
  frames: 300000            # frames per seed for the whole PPO family (null: train.frames)
  hidden: 100
  actor_lr: 1.0e-4
  critic_lr: 1.0e-3
  gamma: 0.99
  gae_lambda: 0.95
  batch_frames: 500
  epochs: 4
  minibatch_size: 64
  clip: 0.2
  entropy_coef: 0.001
  max_grad_norm: 10.0
  critic_warmup_episodes: 200
  teacher_forcing_every: 0
gail:
  teacher_forcing_every: 4  # a supervised step on human pairs every 4 PPO batches
  add_env_reward: true      # r_Human + log D, the form PPO(GAN-VAE) uses, so the two differ only
                            #   by D trained in the loop; log D alone is always negative and taught
                            #   the policy to end dialogues in 2-3 turns (0.51 -> 0.12 success)
  disc_pretrain_steps: 3000 # at most; early stop on the held-out AUC (human vs warm-start rollouts)
airl:
  teacher_forcing_every: 4
  add_env_reward: true      # r_Human + (f - log pi), as gail
  disc_pretrain_steps: 3000
supervised:
  teacher_forcing_every: 4
