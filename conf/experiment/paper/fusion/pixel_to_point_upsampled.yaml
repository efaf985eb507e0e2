# @package _global_
# Table fusion (Top-1 recall, three test areas), row "Pixel-to-Point*": 2to3 fusion on the x4 upsampled tile features
# (the paper's model).
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn

model:
  upsample: true

paper_row: 'Pixel-to-Point*'
