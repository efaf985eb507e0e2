# @package _global_
# Table backbone (point-branch parameters and Top-1 recall, three test areas), row "DGCNN*": dgcnn point encoder
# (per-point form), pixel-to-point* fusion. xyz only, as the table's accuracies (its DGCNN* parameter count includes
# the semantic-label code: see paper/semantic_label/with.yaml).
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn

model:
  upsample: true

paper_row: 'DGCNN*'
