# @package _global_
# Table npt_efficiency (Union Square = test_grid: Top-1, ms per query, memory), row "256": the pixel-to-point* DGCNN
# model on 256 farthest-point-sampled points.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn
  - override /data/sampling: fps

model:
  upsample: true
data:
  sampling:
    num_points: ${point_counts.256}   # the paper's 256 at this scale's sizes (conf/scale/<scale>.yaml: point_counts)

paper_row: '256'
