# The dpwa pipeline. Each stage: one thin script in stages/, the params keys it reads, its outputs.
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
    outs:
      - data/processed
    metrics:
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
    metrics:
      - metrics/data.json

  goals:
    cmd: python -m stages.goals
    deps:
      - stages/goals.py
      - data/raw/multiwoz
      - dpwa_cli/multiwoz/goals.py
    params:
      - data.split_map
      - data.split_maps
    outs:
      - data/goals/goal_model.json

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
      metrics:
        - metrics/autoencoder/${item}.json

  reward:
    foreach:                # name -> state encoder; nohotel = no Hotel dialogues, factored actions
      gan-vae-full: {enc: vae}
      gan-vae-nohotel: {enc: vae}
      gan-ae-full: {enc: ae}
      gan-ae-nohotel: {enc: ae}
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
      metrics:
        - metrics/reward/${key}.json
      plots:
        - plots/reward/${key}.tsv:
            x: epoch
            y: auc_val

metrics:
  - metrics/data.json
