# @package _global_
# Table fusion (Top-1 recall, three test areas), row "Point-to-Pixel*": 3to2 fusion on the x4 upsampled (28 x 28) tile
# feature map.
defaults:
  - override /model: point_to_pixel
  - override /model/point_encoder: dgcnn

model:
  upsample: true

paper_row: 'Point-to-Pixel*'
