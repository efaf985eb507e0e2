# @package _global_
# Regenerates Figure "single_localization" (top-k % recall curves per test area, top-1 in the legend) and Figure
# "localization" (b) (route top-1 accuracy by step per test area, step 10 in the legend): the single-modal ES against
# pixel-to-point* fusion with PointNet and DGCNN.
#
#   geoloc-train -m sweep=single_vs_multi scale=laptop ckpt_path=last hydra/launcher=joblib hydra.launcher.n_jobs=2
#       # one 2-core machine: 15-25 core-minutes a row, a core a job, resumable (all sweeps: benchmarks/run_sweeps.sh)
#   geoloc-train -m sweep=single_vs_multi scale=cpu      # larger CPU sizes (ResNet18 to layer4, 5 epochs: hours a row)
#   geoloc-train -m sweep=single_vs_multi scale=paper    # the paper's sizes, DDP over the GPUs present
#   geoloc-report outputs/train/multirun/single_vs_multi
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm trainer=slurm
# (conf/hydra/launcher/slurm.yaml). A dataset: dataset_dir=<folder>; without one the first job prepares the
# default synthetic city (run geoloc-prepare first when jobs run side by side). Rerun a killed sweep with
# ckpt_path=last (each job resumes its own folder); a subset of rows: experiment=paper/<sweep>/<row>,...
sweep_name: single_vs_multi
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, sweep_figures.py).
report:
  title: 'Single-modal vs multi-modal: Top-1 recall (%) and route top-1 at step 10 (%)'
  paper: single_vs_multi
  table: areas
  metric: recall@1
  route_step: 10
  figures: [top_percent, routes]
hydra:
  sweeper:
    params:
      # one job per row of the table (curve of the figure), in the table's order
      experiment: >-
        paper/single_vs_multi/es,
        paper/single_vs_multi/pixel_to_point_pointnet,
        paper/single_vs_multi/pixel_to_point_dgcnn
