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
