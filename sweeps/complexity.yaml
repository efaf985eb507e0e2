# @package _global_
# Regenerates Table "model_efficiency" (Union Square = test_grid: Top-1 recall, inference time per query, peak memory
# and model size of ES, SAFA-Pol and the four fusions).
#
#   geoloc-train -m sweep=complexity scale=laptop ckpt_path=last hydra/launcher=joblib hydra.launcher.n_jobs=2
#       # one 2-core machine: 15-25 core-minutes a row, a core a job, resumable (all sweeps: benchmarks/run_sweeps.sh)
#   geoloc-train -m sweep=complexity scale=cpu      # larger CPU sizes (ResNet18 to layer4, 5 epochs: hours a row)
#   geoloc-train -m sweep=complexity scale=paper    # the paper's sizes, DDP over the GPUs present
#   geoloc-report outputs/train/multirun/complexity
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm trainer=slurm
# (conf/hydra/launcher/slurm.yaml). A dataset: dataset_dir=<folder>; without one the first job prepares the
# default synthetic city (run geoloc-prepare first when jobs run side by side). Rerun a killed sweep with
# ckpt_path=last (each job resumes its own folder); a subset of rows: experiment=paper/<sweep>/<row>,...
sweep_name: complexity
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, sweep_figures.py).
report:
  title: 'Complexity: Top-1 recall (%), time, memory, size'
  paper: complexity
  table: complexity
  metric: recall@1
  area: test_grid
  figures: [bars]
# Each job also measures its model after testing (params, size, median ms per query, peak memory at batch 1,
# on the job's device) into complexity.json: the table's time, memory and size columns.
callbacks:
  complexity:
    _target_: geoloc.training.complexity_callback.ComplexityCallback
    output_dir: ${paths.output_dir}
    area: test_grid   # Union Square, where the paper measured
    batch_size: 1
    warmup: 5
    repeats: 20
hydra:
  sweeper:
    params:
      # one job per row of the table (curve of the figure), in the table's order
      experiment: >-
        paper/complexity/es,
        paper/complexity/safa_pol,
        paper/complexity/concat,
        paper/complexity/add,
        paper/complexity/point_to_pixel,
        paper/complexity/pixel_to_point
