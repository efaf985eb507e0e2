# @package _global_
# Figures agg_opt (a) (single-image recall) and localization (c) (routes at Wall Street = test_irregular), curve
# "SAFA": spatial-aware feature aggregation, 2-D only.
defaults:
  - override /model: safa

paper_row: SAFA
