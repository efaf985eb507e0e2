# @package _global_
# Figures single_localization (top-k % recall) and localization (b) (route accuracy by step), curve "Ours
# (PointNet*)": pixel-to-point* fusion with PointNet.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: pointnet

model:
  upsample: true

paper_row: 'Ours (PointNet*)'
