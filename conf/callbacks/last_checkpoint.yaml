# <run folder>/checkpoints/last.ckpt, what ckpt_path=last resumes: written after every epoch, or
# every `every_n_train_steps` optimiser steps when that is set instead (a resume mid-epoch is exact).
# The file is latest.ckpt (replaced atomically), last.ckpt a link to it.
last_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: latest
  monitor: null
  save_top_k: 1
  save_last: link
  enable_version_counter: false
  every_n_train_steps: null
  every_n_epochs: null
