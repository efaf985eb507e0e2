# @package _global_
# Regenerates Table "dimension" (Top-1 recall per test area on 16-, 32-, 64-, 128-D PCA and the full embedding of one
# trained model). Evaluation only: geoloc-eval on one checkpoint (the paper's pixel-to-point* DGCNN model).
#
#   geoloc-eval -m sweep=embedding_dim ckpt_path=<checkpoint> [dataset_dir=<folder>]
#   geoloc-report outputs/eval/multirun/<checkpoint>/embedding_dim
# <checkpoint>: the checkpoint's run folder and a hash (geoloc-eval prints the folder). The scale is the
# checkpoint's, e.g. the paper's model of the fusion sweep at either scale:
#   ckpt_path='outputs/train/multirun/fusion/5_pixel_to_point_upsampled,scale=laptop,seed=0/checkpoints/best.ckpt'
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm
# hydra.launcher.gpus_per_node=1. dataset_dir: default the checkpoint's training dataset.
sweep_name: embedding_dim
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, sweep_figures.py).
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
