# @package _global_
# Regenerates Figure "agg_opt" (b) (top-k % recall per test area of SAFA and SAFA-Pol trained with Adam, the paper's
# "*", and with ASAM around AdamW).
#
#   geoloc-train -m sweep=optimizer scale=laptop ckpt_path=last hydra/launcher=joblib hydra.launcher.n_jobs=2
#       # one 2-core machine: 15-25 core-minutes a row, a core a job, resumable (all sweeps: benchmarks/run_sweeps.sh)
#   geoloc-train -m sweep=optimizer scale=cpu      # larger CPU sizes (ResNet18 to layer4, 5 epochs: hours a row)
#   geoloc-train -m sweep=optimizer scale=paper    # the paper's sizes, DDP over the GPUs present
#   geoloc-report outputs/train/multirun/optimizer
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm trainer=slurm
# (conf/hydra/launcher/slurm.yaml). A dataset: dataset_dir=<folder>; without one the first job prepares the
# default synthetic city (run geoloc-prepare first when jobs run side by side). Rerun a killed sweep with
# ckpt_path=last (each job resumes its own folder); a subset of rows: experiment=paper/<sweep>/<row>,...
sweep_name: optimizer
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, sweep_figures.py).
report:
  title: 'Optimizer (* = Adam, otherwise ASAM): Top-1 recall (%)'
  paper: optimizer
  table: areas
  metric: recall@1
  figures: [top_percent]
  # the paper's directions (docs/results.md): each model with Adam against itself with ASAM
  reference: {'SAFA*': SAFA, 'SAFA-Pol*': SAFA-Pol}
hydra:
  sweeper:
    params:
      # one job per row of the table (curve of the figure), in the table's order
      experiment: >-
        paper/optimizer/safa_adam,
        paper/optimizer/safa_asam,
        paper/optimizer/safa_pol_adam,
        paper/optimizer/safa_pol_asam
