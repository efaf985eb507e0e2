# @package _global_
# Figures agg_opt (a) (single-image recall) and localization (c) (routes at Wall Street = test_irregular), curve
# "SAFA-Pol": SAFA on polar-transformed tiles, 2-D only.
defaults:
  - override /model: safa_pol

paper_row: 'SAFA-Pol'
