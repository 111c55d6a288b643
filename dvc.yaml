# The dpwa pipeline. Each stage: one thin script in stages/ given the paths it reads and writes,
# the params keys it reads, its outputs. Paths and names: dpwa_cli/layout.py (tests/test_layout.py
# checks that this file agrees with it); the pairs: pairs.yaml.
# Every output is `persist: true`: DVC then never deletes it before running the stage (it would on
# any path that skips the params stage: `--single-item`, `--downstream`), so a stage that refuses
# its params leaves its outputs as they were; each stage replaces its outputs whole (atomic.py).
vars:
  - pairs.yaml   # `pairs`: the agent x reward pairs, one row each (the file says what each
                 # field means); one train@ and one evaluate@ stage per row

stages:
  params:                   # the whole params.yaml checked first, so `dvc repro` refuses a bad
                            # value before any stage runs; the mark is the same bytes whenever
                            # the file is valid
    cmd: python -m stages.params --params params.yaml --pairs pairs.yaml --out metrics/params.json
    deps:
      - params.yaml
      - pairs.yaml          # its rows, checked whole (a bad row refused before any train@ runs)
      - stages/params.py
      - dpwa_cli/pipeline/params.py
      - dpwa_cli/params.py
      - dpwa_cli/params_schema.py
    outs:
      - metrics/params.json:
          cache: false
          persist: true

  fetch:
    cmd: python -m stages.fetch --no-progress --out data/raw/multiwoz
    deps:
      - stages/fetch.py
      - metrics/params.json   # the params stage passed
      - dpwa_cli/pipeline/fetch.py
      - dpwa_cli/data/fetch.py
      - dpwa_cli/data/splits.py
      - dpwa_cli/data/manifest.json
    params:
      - data.source
      - data.mirror_dir
      - data.split_map
      - data.split_maps
    outs:
      - data/raw/multiwoz:
          persist: true

  preprocess:
    cmd: python -m stages.preprocess --raw data/raw/multiwoz --out data/processed --metrics metrics/preprocess.json
    deps:
      - stages/preprocess.py
      - metrics/params.json   # the params stage passed
      - dpwa_cli/pipeline/preprocess.py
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
      - data/processed:
          persist: true
      - metrics/preprocess.json:
          persist: true

  vocab:
    cmd: >-
      python -m stages.vocab --processed data/processed --raw data/raw/multiwoz --out data/vocab
      --preprocess-metrics metrics/preprocess.json --metrics metrics/data.json
    deps:
      - stages/vocab.py
      - metrics/params.json   # the params stage passed
      - dpwa_cli/pipeline/vocab.py
      - data/processed
      - data/raw/multiwoz
      - dpwa_cli/multiwoz/actions.py
    params:
      - vocab.size
      - vocab.recipe
      - vocab.counts
    outs:
      - data/vocab:
          persist: true
      - metrics/data.json:
          persist: true

  goals:
    cmd: python -m stages.goals --raw data/raw/multiwoz --out-dir data/goals
    deps:
      - stages/goals.py
      - metrics/params.json   # the params stage passed
      - dpwa_cli/pipeline/goals.py
      - data/raw/multiwoz
      - dpwa_cli/multiwoz/goals.py
      - dpwa_cli/multiwoz/goal_models.py
    params:
      - data.split_map
      - data.split_maps
    outs:
      - data/goals:            # convlab1.json, convlab2.json, corpus.json
          persist: true

  autoencoder:
    foreach: [vae, ae]
    do:
      cmd: >-
        python -m stages.autoencoder --kind ${item} --no-progress
        --train data/processed/train.parquet --val data/processed/val.parquet
        --out models/autoencoder/${item}.pt --metrics metrics/autoencoder/${item}.json
      deps:
        - stages/autoencoder.py
        - metrics/params.json   # the params stage passed
        - dpwa_cli/pipeline/autoencoder.py
        - dpwa_cli/reward/autoencoder.py
        - dpwa_cli/reward/data.py
        - dpwa_cli/data/tables.py
        - dpwa_cli/seeding.py
        - data/processed
      params:
        - base.seed
        - autoencoder
      outs:
        - models/autoencoder/${item}.pt:
            persist: true
        - metrics/autoencoder/${item}.json:
            persist: true

  reward:
    foreach:                # name -> state encoder; nohotel = no Hotel dialogues, factored actions
      gan-vae-full: {enc: vae}
      gan-vae-nohotel: {enc: vae}
      gan-ae-full: {enc: ae}
      gan-ae-nohotel: {enc: ae}
      gan-vae-fullfactored: {enc: vae}   # all domains, factored actions (transfer study)
      gan-vae-nohotel-nodomain: {enc: vae}   # no Hotel, factored actions without domain bits
    do:
      cmd: >-
        python -m stages.reward --name ${key} --no-progress
        --train data/vocab/train.parquet --val data/vocab/val.parquet --vocab data/vocab/actions.json
        --encoder models/autoencoder/${item.enc}.pt --out models/reward/${key}
        --metrics metrics/reward/${key}.json --plot plots/reward/${key}.tsv
      deps:
        - stages/reward.py
        - metrics/params.json   # the params stage passed
        - dpwa_cli/pipeline/reward.py
        - dpwa_cli/reward
        - dpwa_cli/multiwoz/actions.py
        - dpwa_cli/data/tables.py
        - dpwa_cli/seeding.py
        - dpwa_cli/curves.py
        - dpwa_cli/checkpoints.py
        - data/vocab
        - models/autoencoder/${item.enc}.pt
      params:
        - base.seed
        - reward
      outs:
        - models/reward/${key}/model.pt:
            persist: true
        - models/reward/${key}/checkpoint.pt:
            persist: true
        - metrics/reward/${key}.json:
            persist: true
      plots:
        - plots/reward/${key}.tsv:
            x: epoch
            y: auc_val
            persist: true

  transfer:                 # why the no-Hotel reward helps or hurts Hotel goals (paper §5.3)
    cmd: >-
      python -m stages.transfer --vocab data/vocab/actions.json --table data/vocab/val.parquet
      --models models/reward/gan-vae-full/model.pt models/reward/gan-vae-fullfactored/model.pt
      models/reward/gan-vae-nohotel/model.pt models/reward/gan-vae-nohotel-nodomain/model.pt
      --out metrics/transfer.json
    deps:
      - stages/transfer.py
      - metrics/params.json   # the params stage passed
      - dpwa_cli/pipeline/transfer.py
      - dpwa_cli/reward/transfer.py
      - dpwa_cli/reward/model.py
      - dpwa_cli/reward/data.py
      - dpwa_cli/data/tables.py
      - dpwa_cli/multiwoz/actions.py
      - data/vocab
      - models/reward/gan-vae-full/model.pt
      - models/reward/gan-vae-fullfactored/model.pt
      - models/reward/gan-vae-nohotel/model.pt
      - models/reward/gan-vae-nohotel-nodomain/model.pt
    params:
      - base.seed
    outs:
      - metrics/transfer.json:
          cache: false
          persist: true

  pretrain:
    cmd: python -m stages.pretrain --out models/pretrain --metrics metrics/pretrain.json
    deps:
      - stages/pretrain.py
      - metrics/params.json   # the params stage passed
      - dpwa_cli/pipeline/pretrain.py
      - dpwa_cli/pipeline/train.py
      - dpwa_cli/pipeline/runs.py
      - dpwa_cli/agents
      - dpwa_cli/reward/model.py
      - dpwa_cli/reward/wrappers.py
      - dpwa_cli/data/tables.py
      - dpwa_cli/seeding.py
      - dpwa_cli/curves.py
      - dpwa_cli/checkpoints.py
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
      - models/pretrain:
          persist: true
      - metrics/pretrain.json:
          persist: true

  train:
    foreach: ${pairs}
    do:
      cmd: python -m stages.train --pair ${key} --out models/policy/${key} --metrics metrics/train/${key}.json
      deps:
        - stages/train.py
        - metrics/params.json   # the params stage passed
        - dpwa_cli/pipeline/train.py
        - dpwa_cli/pipeline/runs.py
        - dpwa_cli/agents
        - dpwa_cli/reward/model.py
        - dpwa_cli/reward/wrappers.py
        - dpwa_cli/data/tables.py
        - dpwa_cli/seeding.py
        - dpwa_cli/curves.py
        - dpwa_cli/checkpoints.py
        - dpwa_cli/sim
        - dpwa_cli/multiwoz
        - data/vocab
        - data/goals
        - data/raw/multiwoz
        - ${item.inputs.reward}
        - ${item.inputs.start}
        - models/reward/${train.monitor_reward}/model.pt   # the monitor every curve logs (Fig. 2)
      params:
        - base.seed
        - train.seeds
        - train.frames
        - train.eval_every
        - train.eval_episodes
        - train.world
        - train.success_criterion
        - train.monitor_reward
        - ${item.algorithm}
        - ${item.variant}
        - goals.model
      outs:
        - models/policy/${key}:
            persist: true
        - metrics/train/${key}.json:    # per-seed details (cached: `dvc checkout` restores it)
            persist: true

  evaluate:
    foreach: ${pairs}
    do:
      cmd: >-
        python -m stages.evaluate --pair ${key} --out metrics/eval/${key}.json
        --dialogues metrics/dialogues/${key}.parquet
      deps:
        - stages/evaluate.py
        - metrics/params.json   # the params stage passed
        - dpwa_cli/pipeline/evaluate.py
        - dpwa_cli/pipeline/runs.py
        - dpwa_cli/failures       # the failure causes and the per-dialogue table
        - models/policy/${key}
        - data/goals
      params:
        - base.profile
        - data.split_map
        - train.seeds
        - train.world
        - goals.model
        - evaluate
      outs:
        - metrics/eval/${key}.json:     # per-seed and per-world details, read by report (cached)
            persist: true
        - metrics/dialogues/${key}.parquet:   # every dialogue: verdict and failure causes (cached)
            persist: true

  baseline:
    foreach: [rule, random, supervised-warmup]
    do:
      cmd: >-
        python -m stages.evaluate --baseline ${item} --out metrics/eval/${item}.json
        --dialogues metrics/dialogues/${item}.parquet
      deps:
        - stages/evaluate.py
        - metrics/params.json   # the params stage passed
        - dpwa_cli/pipeline/evaluate.py
        - dpwa_cli/failures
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
            persist: true
        - metrics/dialogues/${item}.parquet:
            persist: true

  report:
    cmd: >-
      python -m stages.report --metrics-dir metrics --policy-dir models/policy
      --judges reports/judges.json --warm-start models/pretrain/policy.pt --out reports
    deps:
      - stages/report.py
      - metrics/params.json   # the params stage passed
      - dpwa_cli/pipeline/report.py
      - dpwa_cli/pipeline/machine.py   # the machine it records (provenance.json, results.md)
      - dpwa_cli/report
      - dpwa_cli/failures       # the per-dialogue table's reader and the causes' order
      - metrics/eval            # all evaluate@* and baseline@* outputs
      - metrics/dialogues       # their per-dialogue tables (why dialogues fail)
      - metrics/reward
      - metrics/data.json
      - metrics/pretrain.json
      - metrics/transfer.json
      - models/policy           # the learning curves of every train@* stage (and the best
                                # checkpoints whose hash a judge entry must match)
      - models/pretrain/policy.pt   # the warm start, whose hash its judge entries must match
      - reports/judges.json     # the external judges' results (tools/judge.py). DVC refuses a
                                # missing dependency, so the file is committed to git and always
                                # present: `{}` when nothing is judged (its table columns say so);
                                # empty it rather than delete it
    params:
      - base.profile
      - data.split_map
      - train.eval_every        # how many evaluations a seed's curve holds
      - train.monitor_reward
    outs:
      - reports/results.md:
          cache: false
          persist: true
      - reports/figures:
          cache: false
          persist: true
      - reports/curves:
          cache: false
          persist: true
      - reports/metrics.json:   # every summary number of the report (plain output)
          cache: false
          persist: true
      - reports/seeds:          # every per-seed value the Claims test
          cache: false
          persist: true
      - reports/run:            # the run's params.yaml, dvc.lock and the report's revision
          cache: false
          persist: true
      - reports/metrics:        # a small file per pair and reward model (success, turns, AUCs)
          cache: false
          persist: true
    metrics:
      - reports/headline.json:  # the one metrics file: success by world and pair
          cache: false
          persist: true

# `dvc metrics show` / `dvc metrics diff` / `dvc exp show`: the headline (success by world and
# pair, one file, so the experiment table stays narrow; README: a `dvc exp show` recipe). Stage
# summaries and per-pair files are plain outputs; name them to compare them, e.g.
# `dvc metrics diff reports/metrics/dqn-gan-vae.json metrics/reward/gan-vae-full.json`.
metrics:
  - reports/headline.json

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
        reports/curves/transfer-dqn-gan-vae-nohotel-nodomain.tsv: success_mean
  - reports/figures
