# Output folders are named from the task, the experiment and the overrides, never from a
# timestamp alone: outputs/<task>/<experiment>/<overrides>/ for a run and
# outputs/<task>/multirun/<sweep>/<job>_<experiment file>[,<overrides>]/ for a multirun, e.g.
# 5_pixel_to_point_upsampled,scale=cpu for a sweep file's row (see geoloc/naming.py).
run:
  dir: ${paths.output_root}/${task_name}/${geoloc_run_name:${hydra:runtime.choices.experiment},${hydra:job.override_dirname}}
sweep:
  # resolved before any job exists (no ${hydra:...} resolver then): the hydra node is read directly
  dir: ${paths.output_root}/${task_name}/multirun/${geoloc_sweep_name:${oc.select:sweep_name,null},${hydra.runtime.choices.experiment}}
  subdir: ${geoloc_job_name:${hydra:job.num},${hydra:runtime.choices.experiment},${hydra:job.override_dirname}}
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
        - hparams_search
        - dataset_dir
        - ckpt_path
        - embeddings
        - paths.output_root
        - paths.data_root
        - hydra.run.dir
        - hydra.sweep.dir
        - hydra/launcher
# The app's config against its schema (geoloc/config_schema: keys, types, ranges) before the run folder is made:
# a bad value is one line naming the key, and nothing is written.
callbacks:
  config_schema:
    _target_: geoloc.config_schema.check.SchemaCheck
# --help: the app's own header (its root config sets hydra.help.header: what it does, an example), then
# only the groups and options this app accepts (geoloc/help_listing.py), then the composed config.
help:
  app_name: geoloc-${hydra.job.name}
  footer: |-
    Hydra's own groups (hydra/launcher=joblib|submitit_local|slurm, hydra/sweeper=...): --hydra-help
    Tab completion in bash: eval "$$(${hydra.help.app_name} -sc install=bash)"   (README: Set-up)
  template: |-
    ${hydra.help.header}
    == Config groups (group=option) ==
    ${geoloc_help_groups:}

    == Config (override any key: key=value; add one: +key=value) ==
    $CONFIG
    ${hydra.help.footer}
