# @package _global_
# Table robustness (Top-1 recall at Union Square = test_grid), row "Random Point Sampling", column 256: random point
# sampling of 256 points per crop; the paper's pixel-to-point* DGCNN model.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn
  - override /data/sampling: random

model:
  upsample: true
data:
  sampling:
    num_points: ${point_counts.256}   # the paper's 256 at this scale's sizes (conf/scale/<scale>.yaml: point_counts)

paper_row: Random Point Sampling
paper_column: '256'
