# @package _global_
# Table robustness (Top-1 recall at Union Square = test_grid), row "Farthest Point Sampling", column 1024: farthest
# point sampling of 1024 points per crop; the paper's pixel-to-point* DGCNN model.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn
  - override /data/sampling: fps

model:
  upsample: true
data:
  sampling:
    num_points: ${point_counts.1024}   # the paper's 1024 at this scale's sizes (conf/scale/<scale>.yaml: point_counts)

paper_row: Farthest Point Sampling
paper_column: '1024'
