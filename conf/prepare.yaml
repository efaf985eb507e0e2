# geoloc-prepare: world -> dataset folder in the published layout.
defaults:
  - paths: default
  - hydra: default
  - _self_
  - experiment: null
  - optional local: default

task_name: prepare
# Where the dataset is written; a relative path is taken from the working directory.
dataset_dir: ${paths.data_root}/default
seed: 0
