# @package _global_
# Figure agg_opt (b) (single-image recall), curve "SAFA": SAFA trained with ASAM around AdamW.
defaults:
  - override /model: safa
  - override /optimizer: asam

paper_row: SAFA
