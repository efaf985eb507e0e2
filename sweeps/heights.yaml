# @package _global_
# Regenerates no table of the paper (beyond it, issue 14: the paper has no such ablation): where the 2.5D gain
# comes from. The pixel-to-point* DGCNN model on the cloud's real heights and on flat heights
# (data.point_heights=flat: every point on the ground, its label kept), and the 2-D baseline SAFA-Pol; the report
# gives the gain of real over flat heights (what the heights carry), of flat heights over 2-D (what the labelled
# footprints carry) and the heights' share of the whole 2.5D gain. No paper numbers.
#
#   geoloc-train -m sweep=heights scale=laptop ckpt_path=last hydra/launcher=joblib hydra.launcher.n_jobs=2
#       # one 2-core machine: 15-25 core-minutes a row, a core a job, resumable (all sweeps: benchmarks/run_sweeps.sh)
#   geoloc-train -m sweep=heights scale=demo optimizer=adamw ckpt_path=last hydra/launcher=joblib \
#       hydra.launcher.n_jobs=2      # make demo's two models exactly, and flat heights (docs/performance.md)
#   geoloc-train -m sweep=heights scale=cpu      # larger CPU sizes (ResNet18 to layer4, 5 epochs: hours a row)
#   geoloc-train -m sweep=heights scale=paper    # the paper's sizes, DDP over the GPUs present
#   geoloc-report outputs/train/multirun/heights
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm trainer=slurm
# (conf/hydra/launcher/slurm.yaml). A dataset: dataset_dir=<folder>; without one the first job prepares the
# default synthetic city (run geoloc-prepare first when jobs run side by side). Rerun a killed sweep with
# ckpt_path=last (each job resumes its own folder); a subset of rows: experiment=paper/<sweep>/<row>,...
sweep_name: heights
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, sweep_figures.py).
report:
  title: 'Heights: Top-1 recall (%) with real and flat point heights and without points'
  paper: heights
  table: areas
  metric: recall@1
  figures: [bars]
  # gain tables: (better, worse) rows of each difference, in points; share: the first gain over the last
  gains:
    - [Real heights, Flat heights]
    - [Flat heights, SAFA-Pol (2-D)]
    - [Real heights, SAFA-Pol (2-D)]
  note: Beyond the paper (it has no such ablation), so no paper numbers.
hydra:
  sweeper:
    params:
      # one job per row of the table (curve of the figure), in the table's order
      experiment: >-
        paper/heights/real,
        paper/heights/flat,
        paper/heights/safa_pol
