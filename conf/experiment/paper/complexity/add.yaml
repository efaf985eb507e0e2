# @package _global_
# Table model_efficiency (Union Square = test_grid: Top-1, ms per query, memory, size), row "Ours-add": global fusion
# by addition, DGCNN.
defaults:
  - override /model: add
  - override /model/point_encoder: dgcnn

paper_row: 'Ours-add'
