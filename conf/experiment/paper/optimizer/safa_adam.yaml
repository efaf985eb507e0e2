# @package _global_
# Figure agg_opt (b) (single-image recall), curve "SAFA*": SAFA trained with Adam.
defaults:
  - override /model: safa
  - override /optimizer: adam

paper_row: 'SAFA*'
