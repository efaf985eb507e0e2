# @package _global_
# Figures single_localization (top-k % recall) and localization (b) (route accuracy by step), curve "ES": the
# single-modal reference (retrained ES, 2-D only).
defaults:
  - override /model: es

paper_row: ES
