# @package _global_
# Regenerates Table "backbone" (point-branch parameters and Top-1 recall per test area of PointNet, PointNet++, Point
# Transformer and DGCNN with add fusion, PointNet* and DGCNN* with pixel-to-point* fusion).
#
#   geoloc-train -m sweep=encoders scale=laptop seed=0,1,2 ckpt_path=last hydra/launcher=joblib hydra.launcher.n_jobs=2
#       # one 2-core machine: 15-25 core-minutes a row, a core a job, resumable (all sweeps: benchmarks/run_sweeps.sh)
#   geoloc-train -m sweep=encoders scale=cpu      # larger CPU sizes (ResNet18 to layer4, 5 epochs: hours a row)
#   geoloc-train -m sweep=encoders scale=paper    # the paper's sizes, DDP over the GPUs present
#   geoloc-report outputs/train/multirun/encoders
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm trainer=slurm
# (conf/hydra/launcher/slurm.yaml). A dataset: dataset_dir=<folder>; without one the first job prepares the
# default synthetic city (run geoloc-prepare first when jobs run side by side). Rerun a killed sweep with
# ckpt_path=last (each job resumes its own folder); a subset of rows: experiment=paper/<sweep>/<row>,...
sweep_name: encoders
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, sweep_figures.py).
report:
  title: 'Point cloud encoder: parameters and Top-1 recall (%)'
  paper: encoders
  table: areas
  metric: recall@1
  extra_columns: [params]
  figures: [bars]
hydra:
  sweeper:
    params:
      # one job per row of the table (curve of the figure), in the table's order
      experiment: >-
        paper/encoders/pointnet,
        paper/encoders/pointnet2,
        paper/encoders/point_transformer,
        paper/encoders/dgcnn,
        paper/encoders/pointnet_pixel_to_point,
        paper/encoders/dgcnn_pixel_to_point
