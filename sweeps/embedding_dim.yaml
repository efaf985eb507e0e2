# @package _global_
# Regenerates Table "dimension" (Top-1 recall per test area on 16-, 32-, 64-, 128-D PCA and the full embedding of one
# trained model). Evaluation only: geoloc-eval on one checkpoint (the pixel-to-point* DGCNN model of the paper, e.g.
# outputs/train/multirun/fusion/5_pixel_to_point_upsampled*/checkpoints/best.ckpt).
#
#   geoloc-eval -m sweep=embedding_dim ckpt_path=<checkpoint> scale=cpu      # this machine (small backbones, short schedule)
#   geoloc-eval -m sweep=embedding_dim ckpt_path=<checkpoint> scale=paper    # the paper's sizes, DDP over the GPUs present
#   geoloc-report outputs/eval/multirun/embedding_dim
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm trainer=slurm
# (see conf/hydra/launcher/slurm.yaml). A dataset: dataset_dir=<folder> (default: the synthetic city).
defaults:
  - _base
  - _self_

sweep_name: embedding_dim
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, figures.py).
report:
  title: 'Embedding size: Top-1 recall (%)'
  paper: embedding_dim
  table: areas
  metric: recall@1
  figures: [bars]
hydra:
  sweeper:
    params:
      # one job per row of the table (curve of the figure), in the table's order
      experiment: >-
        paper/embedding_dim/dim_16,
        paper/embedding_dim/dim_32,
        paper/embedding_dim/dim_64,
        paper/embedding_dim/dim_128,
        paper/embedding_dim/dim_4096
