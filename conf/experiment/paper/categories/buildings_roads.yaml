# @package _global_
# Figure agg_opt (c) (single-image recall), curve "4+13": the 2.5D map keeps buildings and residential roads (ids 4,
# 13); pixel-to-point* DGCNN.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn
  - override /data/categories: buildings_roads

model:
  upsample: true

paper_row: '4+13'
