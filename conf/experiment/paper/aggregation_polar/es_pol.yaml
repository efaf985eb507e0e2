# @package _global_
# Figures agg_opt (a) (single-image recall) and localization (c) (routes at Wall Street = test_irregular), curve
# "ES-Pol": ES on polar-transformed tiles, 2-D only.
defaults:
  - override /model: es_pol

paper_row: 'ES-Pol'
