# Global fusion, addition: the tile's SAFA vector + the points' max || avg vector -> FC -> D.
# Takes any point encoder; the paper's encoder table uses it for all four.
defaults:
  - _base
  - point_encoder: dgcnn
  - _self_

name: add
fusion: add
semantic_labels: false
