# @package _global_
# Regenerates Figure "localization" (a) (route top-1 accuracy by step per test area with 50 % culling, solid, and
# without, dashed). Evaluation only: geoloc-eval on one checkpoint (the pixel-to-point* DGCNN model). Beyond the
# paper, the same with the HMM search (evaluation.route.method=hmm, issue 19): one colour per model and search.
#
#   geoloc-eval -m sweep=culling ckpt_path=<checkpoint> [dataset_dir=<folder>]
#   geoloc-report outputs/eval/multirun/<checkpoint>/culling
# <checkpoint>: the checkpoint's run folder and a hash (geoloc-eval prints the folder). The scale is the
# checkpoint's, e.g. the paper's model of the fusion sweep at either scale:
#   ckpt_path='outputs/train/multirun/fusion/5_pixel_to_point_upsampled,scale=laptop,seed=0/checkpoints/best.ckpt'
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm
# hydra.launcher.gpus_per_node=1. dataset_dir: default the checkpoint's training dataset.
sweep_name: culling
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, sweep_figures.py).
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
        paper/culling/no_culling,
        paper/culling/hmm_culling_50,
        paper/culling/hmm_no_culling
