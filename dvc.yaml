# The dpwa pipeline. Each stage: one thin script in stages/, the params keys it reads, its outputs.
vars:
  - pairs:             # agent-reward -> params groups and the artifacts it needs
      dqn-human: {group: dqn, variant: dqn, needs: data/vocab, needs2: data/vocab}
      dqn-gan-ae: {group: dqn, variant: dqn, needs: models/reward/gan-ae-full/model.pt, needs2: data/vocab}
      dqn-gan-vae: {group: dqn, variant: dqn, needs: models/reward/gan-vae-full/model.pt, needs2: data/vocab}
      wdqn-human: {group: dqn, variant: dqn, needs: data/vocab, needs2: data/vocab}
      wdqn-gan-ae: {group: dqn, variant: dqn, needs: models/reward/gan-ae-full/model.pt, needs2: data/vocab}
      wdqn-gan-vae: {group: dqn, variant: dqn, needs: models/reward/gan-vae-full/model.pt, needs2: data/vocab}
      wdqn-keep-human: {group: dqn, variant: dqn, needs: data/vocab, needs2: data/vocab}
      wdqn-keep-gan-ae: {group: dqn, variant: dqn, needs: models/reward/gan-ae-full/model.pt, needs2: data/vocab}
      ppo-human: {group: ppo, variant: ppo, needs: models/pretrain, needs2: data/vocab}
      ppo-gan-vae: {group: ppo, variant: ppo, needs: models/pretrain, needs2: models/reward/gan-vae-full/model.pt}
      gail-adv: {group: ppo, variant: gail, needs: models/pretrain, needs2: data/vocab}
      airl-adv: {group: ppo, variant: airl, needs: models/pretrain, needs2: data/vocab}
      supervised-tf: {group: ppo, variant: supervised, needs: models/pretrain, needs2: data/vocab}
      transfer-dqn-human: {group: dqn, variant: transfer, needs: data/vocab, needs2: data/vocab}
      transfer-dqn-gan-vae: {group: dqn, variant: transfer, needs: models/reward/gan-vae-full/model.pt, needs2: data/vocab}
      transfer-dqn-gan-vae-nohotel: {group: dqn, variant: transfer, needs: models/reward/gan-vae-nohotel/model.pt, needs2: data/vocab}
      transfer-dqn-gan-vae-full-factored: {group: dqn, variant: transfer, needs: models/reward/gan-vae-fullfactored/model.pt, needs2: data/vocab}

stages:
  fetch:
    cmd: python -m stages.fetch
    deps:
      - stages/fetch.py
      - dpwa_cli/data/fetch.py
      - dpwa_cli/data/splits.py
      - dpwa_cli/data/manifest.json
    params:
      - data.source
      - data.mirror_dir
      - data.split_map
      - data.split_maps
    outs:
      - data/raw/multiwoz

  preprocess:
    cmd: python -m stages.preprocess
    deps:
      - stages/preprocess.py
      - data/raw/multiwoz
      - dpwa_cli/data/convlab.py
      - dpwa_cli/data/tables.py
      - dpwa_cli/multiwoz/ontology.py
      - dpwa_cli/multiwoz/db.py
      - dpwa_cli/multiwoz/dst.py
      - dpwa_cli/multiwoz/state.py
      - dpwa_cli/multiwoz/replay.py
    params:
      - data.split_map
      - data.split_maps
      - train.world
    outs:
      - data/processed
      - metrics/preprocess.json

  vocab:
    cmd: python -m stages.vocab
    deps:
      - stages/vocab.py
      - data/processed
      - data/raw/multiwoz
      - dpwa_cli/multiwoz/actions.py
    params:
      - vocab.size
      - vocab.recipe
      - vocab.counts
    outs:
      - data/vocab
      - metrics/data.json

  goals:
    cmd: python -m stages.goals
    deps:
      - stages/goals.py
      - data/raw/multiwoz
      - dpwa_cli/multiwoz/goals.py
      - dpwa_cli/multiwoz/goal_models.py
    params:
      - data.split_map
      - data.split_maps
    outs:
      - data/goals            # convlab1.json, convlab2.json, corpus.json

  autoencoder:
    foreach: [vae, ae]
    do:
      cmd: python -m stages.autoencoder --kind ${item} --no-progress
      deps:
        - stages/autoencoder.py
        - dpwa_cli/reward/autoencoder.py
        - dpwa_cli/reward/data.py
        - dpwa_cli/reward/seeding.py
        - data/processed
      params:
        - base.seed
        - autoencoder
      outs:
        - models/autoencoder/${item}.pt
        - metrics/autoencoder/${item}.json

  reward:
    foreach:                # name -> state encoder; nohotel = no Hotel dialogues, factored actions
      gan-vae-full: {enc: vae}
      gan-vae-nohotel: {enc: vae}
      gan-ae-full: {enc: ae}
      gan-ae-nohotel: {enc: ae}
      gan-vae-fullfactored: {enc: vae}   # all domains, factored actions (transfer study)
    do:
      cmd: python -m stages.reward --name ${key} --no-progress
      deps:
        - stages/reward.py
        - dpwa_cli/reward
        - dpwa_cli/multiwoz/actions.py
        - data/vocab
        - models/autoencoder/${item.enc}.pt
      params:
        - base.seed
        - reward
      outs:
        - models/reward/${key}/model.pt
        - models/reward/${key}/checkpoint.pt:
            persist: true
        - metrics/reward/${key}.json
      plots:
        - plots/reward/${key}.tsv:
            x: epoch
            y: auc_val

  pretrain:
    cmd: python -m stages.pretrain
    deps:
      - stages/pretrain.py
      - dpwa_cli/agents
      - data/vocab
      - data/goals
      - data/raw/multiwoz
    params:
      - base.seed
      - train.world
      - goals.model
      - pretrain
      - ppo
      - gail
      - airl
    outs:
      - models/pretrain
      - metrics/pretrain.json

  train:
    foreach: ${pairs}
    do:
      cmd: python -m stages.train --pair ${key}
      deps:
        - stages/train.py
        - dpwa_cli/agents
        - dpwa_cli/sim
        - dpwa_cli/multiwoz
        - data/vocab
        - data/goals
        - data/raw/multiwoz
        - models/reward/gan-vae-full/model.pt
        - ${item.needs}
        - ${item.needs2}
      params:
        - base.seed
        - train
        - ${item.group}
        - ${item.variant}
        - goals.model
      outs:
        - models/policy/${key}:
            persist: true
        - metrics/train/${key}.json:   # per-seed details: a plain output (see top-level metrics)
            cache: false

  evaluate:
    foreach: ${pairs}
    do:
      cmd: python -m stages.evaluate --pair ${key}
      deps:
        - stages/evaluate.py
        - dpwa_cli/agents/runs.py
        - models/policy/${key}
        - data/goals
      params:
        - base.profile
        - data.split_map
        - train.seeds
        - train.frames
        - train.world
        - goals.model
        - evaluate
      outs:
        - metrics/eval/${key}.json:    # per-seed and per-world details, read by report
            cache: false

  baseline:
    foreach: [rule, random, supervised-warmup]
    do:
      cmd: python -m stages.evaluate --baseline ${item}
      deps:
        - stages/evaluate.py
        - dpwa_cli/sim
        - dpwa_cli/multiwoz
        - data/vocab
        - data/goals
        - models/pretrain
      params:
        - base.profile
        - data.split_map
        - train.world
        - goals.model
        - evaluate
      outs:
        - metrics/eval/${item}.json:
            cache: false

  report:
    cmd: python -m stages.report
    deps:
      - stages/report.py
      - dpwa_cli/report
      - metrics/eval            # all evaluate@* and baseline@* outputs
      - metrics/reward
      - metrics/data.json
      - metrics/pretrain.json
      - models/policy           # the learning curves of every train@* stage
    params:
      - base.profile
      - data.split_map
      - train.monitor_reward
    outs:
      - reports/results.md:
          cache: false
      - reports/figures:
          cache: false
      - reports/curves:
          cache: false
      - reports/metrics.json:   # every summary number of the report (plain output)
          cache: false
    metrics:
      - reports/metrics:        # headline numbers: a small file per pair and reward model
          cache: false

# `dvc metrics show` / `dvc metrics diff`: the report's headline numbers (a file per pair and
# reward model). Stage summaries and per-seed files are plain outputs; name them to compare
# them, e.g. `dvc metrics diff metrics/reward/gan-vae-full.json`.
metrics:
  - reports/metrics

plots:
  - DQN family success (Fig. 1):
      x: frames
      y:
        reports/curves/wdqn-keep-human.tsv: success_mean
        reports/curves/wdqn-keep-gan-ae.tsv: success_mean
        reports/curves/wdqn-human.tsv: success_mean
        reports/curves/wdqn-gan-ae.tsv: success_mean
        reports/curves/wdqn-gan-vae.tsv: success_mean
        reports/curves/dqn-human.tsv: success_mean
        reports/curves/dqn-gan-ae.tsv: success_mean
        reports/curves/dqn-gan-vae.tsv: success_mean
      x_label: training frames
      y_label: success rate (mean over seeds)
  - r_GAN-VAE during training (Fig. 2):
      x: frames
      y:
        reports/curves/dqn-human.tsv: reward_monitor_mean
        reports/curves/dqn-gan-vae.tsv: reward_monitor_mean
  - PPO family success (Fig. 3):
      x: frames
      y:
        reports/curves/ppo-human.tsv: success_mean
        reports/curves/ppo-gan-vae.tsv: success_mean
        reports/curves/gail-adv.tsv: success_mean
        reports/curves/airl-adv.tsv: success_mean
        reports/curves/supervised-tf.tsv: success_mean
  - Transfer to Hotel (Fig. 4):
      x: frames
      y:
        reports/curves/transfer-dqn-human.tsv: success_mean
        reports/curves/transfer-dqn-gan-vae.tsv: success_mean
        reports/curves/transfer-dqn-gan-vae-nohotel.tsv: success_mean
        reports/curves/transfer-dqn-gan-vae-full-factored.tsv: success_mean
  - reports/figures
