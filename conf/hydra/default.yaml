# Output folders are named from the task, the experiment and the overrides, never from a
# timestamp alone: outputs/<task>/<experiment>/<overrides>/ for a run and
# outputs/<task>/multirun/<sweep>/<job>_<overrides>/ for a multirun (see geoloc/apps/runtime.py).
run:
  dir: ${paths.output_root}/${task_name}/${geoloc_run_name:${hydra:runtime.choices.experiment},${hydra:job.override_dirname}}
sweep:
  # resolved before any job exists (no ${hydra:...} resolver then): the hydra node is read directly
  dir: ${paths.output_root}/${task_name}/multirun/${geoloc_sweep_name:${oc.select:sweep_name,null},${hydra.runtime.choices.experiment}}
  subdir: ${hydra:job.num}_${geoloc_path_safe:${hydra:job.override_dirname}}
job:
  chdir: false
  config:
    override_dirname:
      kv_sep: "="
      item_sep: ","
      # Keys that say where things are, not what is run, stay out of folder names.
      exclude_keys:
        - experiment
        - sweep
        - dataset_dir
        - ckpt_path
        - embeddings
        - paths.output_root
        - paths.data_root
        - hydra.run.dir
        - hydra.sweep.dir
        - hydra/launcher
