# @package _global_
# Table fusion (Top-1 recall, three test areas), row "Point-to-Pixel": 3to2 fusion on the 7 x 7 tile feature map.
defaults:
  - override /model: point_to_pixel
  - override /model/point_encoder: dgcnn

model:
  upsample: false

paper_row: 'Point-to-Pixel'
