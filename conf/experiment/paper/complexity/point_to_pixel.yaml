# @package _global_
# Table model_efficiency (Union Square = test_grid: Top-1, ms per query, memory, size), row "Ours-3to2":
# point-to-pixel* fusion (x4 upsampled), DGCNN.
defaults:
  - override /model: point_to_pixel
  - override /model/point_encoder: dgcnn

model:
  upsample: true

paper_row: 'Ours-3to2'
