# @package _global_
# Figure agg_opt (c) (single-image recall), curve "4": the 2.5D map keeps buildings only (id 4); pixel-to-point*
# DGCNN.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn
  - override /data/categories: buildings

model:
  upsample: true

paper_row: '4'
