# ES with the tile polar-transformed into a panorama-like strip first (done inside the model). 2-D only.
defaults:
  - es
  - _self_

name: es_pol
polar: true
# [H, W] of the polar strip; null: [tile_size, 2 x tile_size] (224 x 448).
polar_size: null
