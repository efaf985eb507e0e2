# SAFA: both image feature maps aggregated by spatial-aware feature aggregation (8 heads). 2-D only.
defaults:
  - _base
  - point_encoder: null
  - _self_

name: safa
fusion: null
aggregation: safa
polar: false
