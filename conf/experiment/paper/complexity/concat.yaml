# @package _global_
# Table model_efficiency (Union Square = test_grid: Top-1, ms per query, memory, size), row "Ours-concat": global
# fusion by concatenation, DGCNN.
defaults:
  - override /model: concat
  - override /model/point_encoder: dgcnn

paper_row: 'Ours-concat'
