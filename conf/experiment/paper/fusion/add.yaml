# @package _global_
# Table fusion (Top-1 recall, three test areas), row "Add": global fusion, tile SAFA + point max-avg -> FC.
defaults:
  - override /model: add
  - override /model/point_encoder: dgcnn

paper_row: Add
