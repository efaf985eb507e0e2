# @package _global_
# Figure agg_opt (c) (single-image recall), curve "all": the 2.5D map keeps every semantic category; pixel-to-point*
# DGCNN.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn
  - override /data/categories: all

model:
  upsample: true

paper_row: all
