# @package _global_
# Regenerates Table "robustness" (Top-1 recall at Union Square = test_grid of farthest and random point sampling of
# 256, 512, 1024 and 2048 points; the pixel-to-point* DGCNN model).
#
#   geoloc-train -m sweep=sampling scale=laptop ckpt_path=last hydra/launcher=joblib hydra.launcher.n_jobs=2
#       # one 2-core machine: 15-25 core-minutes a row, a core a job, resumable (all sweeps: benchmarks/run_sweeps.sh)
#   geoloc-train -m sweep=sampling scale=cpu      # larger CPU sizes (ResNet18 to layer4, 5 epochs: hours a row)
#   geoloc-train -m sweep=sampling scale=paper    # the paper's sizes, DDP over the GPUs present
#   geoloc-report outputs/train/multirun/sampling
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm trainer=slurm
# (conf/hydra/launcher/slurm.yaml). A dataset: dataset_dir=<folder>; without one the first job prepares the
# default synthetic city (run geoloc-prepare first when jobs run side by side). Rerun a killed sweep with
# ckpt_path=last (each job resumes its own folder); a subset of rows: experiment=paper/<sweep>/<row>,...
sweep_name: sampling
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, sweep_figures.py).
report:
  title: 'Point sampling strategy x number of points: Top-1 recall (%)'
  paper: sampling
  table: grid
  metric: recall@1
  area: test_grid
  figures: [grid_lines]
hydra:
  sweeper:
    params:
      # one job per row of the table (curve of the figure), in the table's order
      experiment: >-
        paper/sampling/fps_256,
        paper/sampling/fps_512,
        paper/sampling/fps_1024,
        paper/sampling/fps_2048,
        paper/sampling/rps_256,
        paper/sampling/rps_512,
        paper/sampling/rps_1024,
        paper/sampling/rps_2048
