# @package _global_
# scale=laptop with the DGCNN point encoder: a 4-NN graph, as scale=demo (its edge tensors dominate a CPU step).
model:
  point_encoder:
    k: 4
