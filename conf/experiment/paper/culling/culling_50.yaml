# @package _global_
# Figure localization (a) (route top-1 accuracy by step, three test areas), curves "50 % culling": the best half of
# the candidate routes kept per step while more than 100 remain (evaluation only).
evaluation:
  culling: 50.0

paper_row: 50 % culling
