# @package _global_
# Sizes for running every sweep on one 2-core machine (issue 18): scale=demo's sizes (conf/scale/demo.yaml:
# ResNet18 to layer3 on both image branches at width 64, 48 x 96 panoramas, 64 tiles, 128 points, 512-D,
# batch 32, lr 2e-3) with 4 epochs instead of 7 and full precision, because the rows keep the paper's
# optimiser (ASAM: two passes a step, ~1.8x AdamW's time, docs/performance.md) and the sweeps' 78 jobs (seeds
# included) should fit about 8 hours of the machine (they do not yet: see the cost below). 32-true, not the
# demo scale's auto: one precision everywhere keeps the numbers comparable across machines (and without bf16
# matrix instructions bf16 autocast halves a step's speed: 8.0 vs 4.0 s a pixel-to-point step, commit fa7fca1).
# Cost: one epoch at these sizes in 32-true with AdamW was measured at 559 s (pixel-to-point) and 369-388 s
# (SAFA-Pol) on one core of the 2-core VM without bf16 instructions (docs/performance.md, "Measured on a CPU
# without bf16 instructions"). Estimated from that (not run at this scale): with ASAM (x ~1.8) and 4 epochs a
# fused row is ~65 core-minutes and a 2-D row ~45, not the ~10 issue 18 asks for; all 78 jobs ~40 h here.
# On a CPU with bf16 matrix units the demo's bf16 epochs took ~115 s and ~67 s. This scale fits the sizes every
# row can build at; its cost still has to come down (fewer locations per epoch or smaller inputs) before the
# sweeps fit a night.
# Point-encoder widths of the fused models: scale/model/laptop_<model>.yaml (and scale/point_encoder/
# laptop_dgcnn.yaml, the 4-NN).
#   geoloc-train -m sweep=<name> scale=laptop          (benchmarks/run_sweeps.sh runs them all)
defaults:
  - demo
trainer:
  max_epochs: 4
  precision: 32-true
