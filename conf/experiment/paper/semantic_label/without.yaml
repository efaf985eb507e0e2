# @package _global_
# Table feature (Top-1 recall, three test areas), row "-": xyz only (the pixel-to-point* DGCNN model).
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn

model:
  upsample: true
  semantic_labels: false

paper_row: without semantic labels
