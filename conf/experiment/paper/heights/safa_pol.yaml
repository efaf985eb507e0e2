# @package _global_
# Heights table (beyond the paper, issue 14), row "SAFA-Pol (2-D)": the paper's best 2-D model, no point cloud.
defaults:
  - override /model: safa_pol

paper_row: SAFA-Pol (2-D)
