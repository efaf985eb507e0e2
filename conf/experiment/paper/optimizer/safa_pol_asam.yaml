# @package _global_
# Figure agg_opt (b) (single-image recall), curve "SAFA-Pol": SAFA-Pol trained with ASAM around AdamW.
defaults:
  - override /model: safa_pol
  - override /optimizer: asam

paper_row: 'SAFA-Pol'
