# @package _global_
# Regenerates Table "npt_efficiency" (Union Square = test_grid: Top-1 recall, inference time per query and peak memory
# of the pixel-to-point* DGCNN model on 2048, 1024, 512 and 256 points).
#
#   geoloc-train -m sweep=points scale=laptop ckpt_path=last hydra/launcher=joblib hydra.launcher.n_jobs=2
#       # one 2-core machine: 15-25 core-minutes a row, a core a job, resumable (all sweeps: benchmarks/run_sweeps.sh)
#   geoloc-train -m sweep=points scale=cpu      # larger CPU sizes (ResNet18 to layer4, 5 epochs: hours a row)
#   geoloc-train -m sweep=points scale=paper    # the paper's sizes, DDP over the GPUs present
#   geoloc-report outputs/train/multirun/points
#
# Jobs side by side: hydra/launcher=joblib hydra.launcher.n_jobs=<n>; on SLURM: hydra/launcher=slurm trainer=slurm
# (conf/hydra/launcher/slurm.yaml). A dataset: dataset_dir=<folder>; without one the first job prepares the
# default synthetic city (run geoloc-prepare first when jobs run side by side). Rerun a killed sweep with
# ckpt_path=last (each job resumes its own folder); a subset of rows: experiment=paper/<sweep>/<row>,...
sweep_name: points
# How geoloc-report lays out this sweep's table and figures (geoloc/report/tables.py, sweep_figures.py).
report:
  title: 'Number of points: Top-1 recall (%), time, memory'
  paper: points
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
        paper/points/points_2048,
        paper/points/points_1024,
        paper/points/points_512,
        paper/points/points_256
