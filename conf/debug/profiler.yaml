# @package _global_
# Lightning's simple profiler: time per hook and loop, printed at the end.
defaults:
  - default
trainer:
  max_epochs: 1
  limit_train_batches: 10
  profiler: simple
