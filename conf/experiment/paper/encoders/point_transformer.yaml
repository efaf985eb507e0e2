# @package _global_
# Table backbone (point-branch parameters and Top-1 recall, three test areas), row "PT": point_transformer point
# encoder, global fusion with the add operator.
defaults:
  - override /model: add
  - override /model/point_encoder: point_transformer

paper_row: PT
