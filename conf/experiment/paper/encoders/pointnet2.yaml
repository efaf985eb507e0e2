# @package _global_
# Table backbone (point-branch parameters and Top-1 recall, three test areas), row "Pointnet++": pointnet2 point
# encoder, global fusion with the add operator.
defaults:
  - override /model: add
  - override /model/point_encoder: pointnet2

paper_row: 'Pointnet++'
