# @package _global_
# Regenerates Figure "agg_opt" (c) (top-k % recall per test area of the pixel-to-point* DGCNN model on 2.5D maps of
# buildings only (4), + residential roads (4+13), + water (4+13+19), and every category).
#
#   geoloc-train -m sweep=categories scale=laptop ckpt_path=last hydra/launcher=joblib hydra.launcher.n_jobs=2
#       # one 2-core machine: 15-25 core-minutes a row, a core a job, resumable (all sweeps: benchmarks/run_sweeps.sh)
#   geoloc-train -m sweep=categories scale=cpu      # larger CPU sizes (ResNet18 to layer4, 5 epochs: hours a row)
#   geoloc-train -m sweep=categories scale=paper    # the paper's sizes, DDP over the GPUs present
#   geoloc-report outputs/train/multirun/categories
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm trainer=slurm
# (conf/hydra/launcher/slurm.yaml). A dataset: dataset_dir=<folder>; without one the first job prepares the
# default synthetic city (run geoloc-prepare first when jobs run side by side). Rerun a killed sweep with
# ckpt_path=last (each job resumes its own folder); a subset of rows: experiment=paper/<sweep>/<row>,...
sweep_name: categories
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, sweep_figures.py).
report:
  title: 'Semantic categories of the 2.5D map: Top-1 recall (%)'
  paper: categories
  table: areas
  metric: recall@1
  figures: [top_percent]
hydra:
  sweeper:
    params:
      # one job per row of the table (curve of the figure), in the table's order
      experiment: >-
        paper/categories/buildings,
        paper/categories/buildings_roads,
        paper/categories/buildings_roads_water,
        paper/categories/all
