# @package _global_
# Shared by every sweep file (included through their defaults; not a sweep of its own): each job's folder is
# named after its experiment file, <job number>_<row file>[,<overrides>], e.g. 5_pixel_to_point_upsampled,scale=cpu.
hydra:
  sweep:
    subdir: ${geoloc_job_name:${hydra:job.num},${hydra:runtime.choices.experiment},${hydra:job.override_dirname}}
