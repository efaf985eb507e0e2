# @package _global_
# Sizes for running every sweep on one 2-core machine (issue 18): scale=demo's sizes (conf/scale/demo.yaml:
# ResNet18 to layer3 on both image branches at width 64, 48 x 96 panoramas, 64 tiles, 128 points, 512-D,
# batch 32, lr 2e-3) with 4 epochs instead of 7 and full precision, because the rows keep the paper's
# optimiser (ASAM: two passes a step, ~1.8x AdamW's time, docs/performance.md) and the sweeps' 78 jobs (seeds
# included) must fit about 8 hours of the machine. 32-true, not the demo's bf16-mixed: this machine has no bf16
# matrix instructions, where bf16 autocast halves a step's speed (8.0 vs 4.0 s a pixel-to-point step, commit
# fa7fca1), and one precision everywhere keeps the numbers comparable across machines.
# Cost, estimated (not yet measured; benchmarks/run_sweeps.sh records the real times): the demo's epochs took
# ~115 s (pixel-to-point) and ~67 s (SAFA-Pol) with AdamW and bf16, two side by side on the quiet 2-core VM
# (docs/performance.md "make demo"); / 2 for fp32, x 1.8 for ASAM, x 4 epochs, plus about a minute of testing:
# ~9 core-minutes a row of a fused model, ~6 for a 2-D one. Every row of a sweep trains at these sizes; the
# rows of the sampling and points sweeps set their own point counts (256-2048), which costs those rows more.
# Point-encoder widths of the fused models: scale/model/laptop_<model>.yaml (and scale/point_encoder/
# laptop_dgcnn.yaml, the 4-NN).
#   geoloc-train -m sweep=<name> scale=laptop          (benchmarks/run_sweeps.sh runs them all)
defaults:
  - demo
trainer:
  max_epochs: 4
  precision: 32-true
