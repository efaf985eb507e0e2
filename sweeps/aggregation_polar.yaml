# @package _global_
# Regenerates Figure "agg_opt" (a) (top-k % recall per test area of ES, ES-Pol, SAFA and SAFA-Pol: flattening vs SAFA,
# with and without the polar transform) and Figure "localization" (c) (their route top-1 accuracy by step at Wall
# Street = test_irregular).
#
#   geoloc-train -m sweep=aggregation_polar scale=laptop ckpt_path=last hydra/launcher=joblib hydra.launcher.n_jobs=2
#       # one 2-core machine: 15-25 core-minutes a row, a core a job, resumable (all sweeps: benchmarks/run_sweeps.sh)
#   geoloc-train -m sweep=aggregation_polar scale=cpu      # larger CPU sizes (ResNet18 to layer4, 5 epochs: hours/row)
#   geoloc-train -m sweep=aggregation_polar scale=paper    # the paper's sizes, DDP over the GPUs present
#   geoloc-report outputs/train/multirun/aggregation_polar
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm trainer=slurm
# (conf/hydra/launcher/slurm.yaml). A dataset: dataset_dir=<folder>; without one the first job prepares the
# default synthetic city (run geoloc-prepare first when jobs run side by side). Rerun a killed sweep with
# ckpt_path=last (each job resumes its own folder); a subset of rows: experiment=paper/<sweep>/<row>,...
sweep_name: aggregation_polar
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, sweep_figures.py).
report:
  title: 'Feature aggregation and polar transform: Top-1 recall (%)'
  paper: aggregation_polar
  table: areas
  metric: recall@1
  route_step: 10
  route_areas: [test_irregular]
  figures: [top_percent, routes]
hydra:
  sweeper:
    params:
      # one job per row of the table (curve of the figure), in the table's order
      experiment: >-
        paper/aggregation_polar/es,
        paper/aggregation_polar/es_pol,
        paper/aggregation_polar/safa,
        paper/aggregation_polar/safa_pol
