# @package _global_
# One training, validation and test batch (Lightning's fast_dev_run: no checkpoints, no loggers).
defaults:
  - default
trainer:
  fast_dev_run: true
