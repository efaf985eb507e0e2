# @package _global_
# Table model_efficiency (Union Square = test_grid: Top-1, ms per query, memory, size), row "SAFA-Pol": SAFA on
# polar-transformed tiles, 2-D only.
defaults:
  - override /model: safa_pol

paper_row: 'SAFA-Pol'
