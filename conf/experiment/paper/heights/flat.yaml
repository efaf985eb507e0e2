# @package _global_
# Heights table (beyond the paper, issue 14), row "Flat heights": the same pixel-to-point* DGCNN model with every
# crop point set to the ground (data.point_heights=flat: a flat labelled map, footprints and categories kept).
defaults:
  - override /model: pixel_to_point
  - override /model/point_encoder: dgcnn

model:
  upsample: true
data:
  point_heights: flat

paper_row: Flat heights
