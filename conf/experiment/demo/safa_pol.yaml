# @package _global_
# make demo's 2-D baseline: SAFA-Pol (the paper's best 2-D model) at the demo scale (conf/scale/demo.yaml),
# trained with AdamW (one pass per step; the paper's ASAM takes two).
#   geoloc-train experiment=demo/safa_pol
defaults:
  - override /model: safa_pol
  - override /optimizer: adamw
  - override /scale: demo
  # under a time limit (the demo's), one cosine over the steps that fit it (geoloc/training/time_budget.py)
  - override /callbacks: [default, time_budget]
