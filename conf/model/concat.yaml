# Global fusion, concatenation: the tile's SAFA vector || the points' max || avg vector -> FC -> D.
# Takes any point encoder (model/point_encoder=...).
defaults:
  - _base
  - point_encoder: dgcnn
  - _self_

name: concat
fusion: concat
# 24-D one-hot labels -> learned 3-D code, concatenated with xyz (the paper's "semantic label" rows).
semantic_labels: false
