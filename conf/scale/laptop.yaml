# @package _global_
# Sizes for running every sweep on one 2-core machine (issue 18): scale=demo's sizes (conf/scale/demo.yaml:
# ResNet18 to layer3 on both image branches at width 64, 48 x 96 panoramas, 64 tiles, 128 points, 512-D,
# batch 32, lr 2e-3) and the demo's recipe, AdamW (issue 17: one pass a step where the paper's ASAM takes two,
# ~1.8x the time, docs/performance.md), for 4 epochs on one fixed cosine and in full precision. Only the optimizer
# sweep keeps its rows' own optimisers (Adam against ASAM: its experiments override this one).
# Fixed epochs, not a time budget: the sweeps run for hours on a machine whose speed drifts by half within
# minutes, so rows given the same minutes would not get the same training; given the same steps they do, and a
# row's result is the same whenever it runs (same seed, same data order).
# 32-true, not the demo scale's auto: one precision everywhere keeps the numbers comparable across machines
# (and without bf16 matrix instructions bf16 autocast halves a step's speed: 8.0 vs 4.0 s a pixel-to-point
# step, commit fa7fca1).
# Cost, measured on one core of the 2-core VM without bf16 instructions (docs/performance.md, "A lever at a
# budget where the model learns"): a pixel-to-point row ~25 core-minutes (4 epochs of 103 steps at ~3.2 s,
# the validations and the test), a 2-D row ~15. On a CPU with bf16 matrix units the demo's epochs ran 4-5x
# faster (issue 18's ~10 core-minutes a row); here the 78 jobs take ~14 h of the machine.
# Point-encoder widths of the fused models: scale/model/laptop_<model>.yaml (and scale/point_encoder/
# laptop_dgcnn.yaml, the 4-NN).
#   geoloc-train -m sweep=<name> scale=laptop          (benchmarks/run_sweeps.sh runs them all)
defaults:
  - demo
  - override /optimizer: adamw
trainer:
  max_epochs: 4
  precision: 32-true
