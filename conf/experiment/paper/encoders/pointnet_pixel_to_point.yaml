# @package _global_
# Table backbone (point-branch parameters and Top-1 recall, three test areas), row "Pointnet*": pointnet point encoder
# (per-point form), pixel-to-point* fusion.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: pointnet

model:
  upsample: true

paper_row: 'Pointnet*'
