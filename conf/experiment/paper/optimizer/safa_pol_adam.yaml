# @package _global_
# Figure agg_opt (b) (single-image recall), curve "SAFA-Pol*": SAFA-Pol trained with Adam.
defaults:
  - override /model: safa_pol
  - override /optimizer: adam

paper_row: 'SAFA-Pol*'
