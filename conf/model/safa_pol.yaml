# SAFA-Pol: SAFA with the tile polar-transformed first (inside the model); SAFA(98) on both branches.
# The paper's best 2-D model. 2-D only.
defaults:
  - safa
  - _self_

name: safa_pol
polar: true
# [H, W] of the polar strip; null: [tile_size, 2 x tile_size] (224 x 448).
polar_size: null
