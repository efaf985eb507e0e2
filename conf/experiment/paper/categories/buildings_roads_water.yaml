# @package _global_
# Figure agg_opt (c) (single-image recall), curve "4+13+19": the 2.5D map keeps buildings, residential roads and water
# (ids 4, 13, 19); pixel-to-point* DGCNN.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn
  - override /data/categories: buildings_roads_water

model:
  upsample: true

paper_row: '4+13+19'
