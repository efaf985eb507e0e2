# @package _global_
# Sizes for running every sweep on one 2-core machine (issue 18): scale=demo's sizes (conf/scale/demo.yaml:
# ResNet18 to layer3 on both image branches at width 64, 48 x 96 panoramas, 64 tiles, 128 points, 512-D,
# batch 32, bf16-mixed, lr 2e-3) with 3 epochs instead of 7, because the rows keep the paper's optimiser
# (ASAM: two passes a step, ~1.8x AdamW's time, docs/performance.md) and the sweeps' 78 jobs (seeds included)
# must fit about 8 hours of the machine: ~10 core-minutes a row of a fused model, less for the 2-D ones
# (estimated from the demo's measured epochs: ~105 s AdamW on a quiet core, x 1.8 for ASAM, x 3, plus the test;
# to be confirmed by the first run). Every row of a sweep trains at these sizes; the rows of the sampling and
# points sweeps set their own point counts (256-2048), which costs those rows more. Point-encoder widths of
# the fused models: scale/model/laptop_<model>.yaml (and scale/point_encoder/laptop_dgcnn.yaml, the 4-NN).
#   geoloc-train -m sweep=<name> scale=laptop          (benchmarks/run_sweeps.sh runs them all)
defaults:
  - demo
trainer:
  max_epochs: 3
