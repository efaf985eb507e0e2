# @package _global_
# Table model_efficiency (Union Square = test_grid: Top-1, ms per query, memory, size), row "Ours-2to3":
# pixel-to-point* fusion (x4 upsampled), DGCNN.
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn

model:
  upsample: true

paper_row: 'Ours-2to3'
