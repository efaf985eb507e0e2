# @package _global_
# Regenerates Figure "localization" (a) (route top-1 accuracy by step per test area with 50 % culling, solid, and
# without, dashed). Evaluation only: geoloc-eval on one checkpoint (the pixel-to-point* DGCNN model).
#
#   geoloc-eval -m sweep=culling ckpt_path=<checkpoint> scale=cpu      # this machine (small backbones, short schedule)
#   geoloc-eval -m sweep=culling ckpt_path=<checkpoint> scale=paper    # the paper's sizes, DDP over the GPUs present
#   geoloc-report outputs/eval/multirun/culling
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm trainer=slurm
# (see conf/hydra/launcher/slurm.yaml). A dataset: dataset_dir=<folder> (default: the synthetic city).
defaults:
  - _base
  - _self_

sweep_name: culling
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, figures.py).
report:
  title: 'Culling strategy: route top-1 accuracy at step 10 (%)'
  paper: culling
  table: areas
  metric: route@10
  figures: [culling]
hydra:
  sweeper:
    params:
      # one job per row of the table (curve of the figure), in the table's order
      experiment: >-
        paper/culling/culling_50,
        paper/culling/no_culling
