# @package _global_
# Figures agg_opt (a) (single-image recall) and localization (c) (routes at Wall Street = test_irregular), curve "ES":
# flattened features + FC (retrained ES), 2-D only.
defaults:
  - override /model: es

paper_row: ES
