# @package _global_
# Figure localization (a) (route top-1 accuracy by step, three test areas), curves "no culling": every candidate route
# kept (evaluation only).
evaluation:
  culling: null

paper_row: no culling
