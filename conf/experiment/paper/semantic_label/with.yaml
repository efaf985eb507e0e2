# @package _global_
# Table feature (Top-1 recall, three test areas), row "checkmark": the 24-D one-hot label -> learned 3-D code (Conv1d
# 24->3), concatenated with xyz.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn

model:
  upsample: true
  semantic_labels: true

paper_row: with semantic labels
