# @package _global_
# Figures single_localization (top-k % recall) and localization (b) (route accuracy by step), curve "Ours (DGCNN*)":
# pixel-to-point* fusion with DGCNN (the paper's model).
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn

model:
  upsample: true

paper_row: 'Ours (DGCNN*)'
