# Central paths. Every output folder derives from output_root; override it (or hydra.run.dir)
# to write elsewhere. root_dir is where the command was started.
root_dir: ${geoloc_launch_dir:}   # Hydra's runtime.cwd (also before a multirun's jobs)
output_root: ${paths.root_dir}/outputs
# The folder of this run (Hydra's run or multirun job folder).
output_dir: ${hydra:runtime.output_dir}
# Generated datasets land here unless dataset_dir says otherwise.
data_root: ${paths.root_dir}/outputs/datasets
