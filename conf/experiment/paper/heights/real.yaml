# @package _global_
# Heights table (beyond the paper, issue 14), row "Real heights": the pixel-to-point* DGCNN model on the point
# cloud's own heights (the paper's model as trained everywhere else).
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn

model:
  upsample: true
data:
  point_heights: true

paper_row: Real heights
