# @package _global_
# Table fusion (Top-1 recall, three test areas), row "Pixel-to-Point": 2to3 fusion on the 7 x 7 tile feature map.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn

model:
  upsample: false

paper_row: 'Pixel-to-Point'
