# @package _global_
# Overfit a few training batches (the loss should go towards zero).
defaults:
  - default
trainer:
  max_epochs: 20
  overfit_batches: 3
