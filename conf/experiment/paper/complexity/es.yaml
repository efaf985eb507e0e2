# @package _global_
# Table model_efficiency (Union Square = test_grid: Top-1, ms per query, memory, size), row "ES": the retrained ES
# baseline (flatten + FC), 2-D only.
defaults:
  - override /model: es

paper_row: ES
