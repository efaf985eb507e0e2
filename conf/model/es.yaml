# ES (Samano et al. 2020), retrained: ResNet50 panorama / ResNet18 tile, each flattened and mapped by
# two FC layers to the embedding. 2-D only. (The original ES embedding was 16-D: model.embedding_dim=16.)
defaults:
  - _base
  - point_encoder: null
  - _self_

name: es
fusion: null
aggregation: flatten_fc
polar: false
# Hidden width of the two-layer FC head of each branch (published: 1024 panorama, 512 tile).
es_hidden:
  panorama: 1024
  tile: 512
