# @package _global_
# make demo's 2.5D model: pixel-to-point fusion with DGCNN (the paper's best model) at the demo scale
# (conf/scale/demo.yaml, with the point encoder of conf/scale/model/demo_pixel_to_point.yaml), trained with
# AdamW like the 2-D baseline.
#   geoloc-train experiment=demo/pixel_to_point
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn
  - override /optimizer: adamw
  - override /scale: demo
  # under a time limit (the demo's), one cosine over the steps that fit it (geoloc/training/time_budget.py)
  - override /callbacks: [default, time_budget]
