# @package _global_
# scale=laptop with model=concat: the narrow point encoder of scale=cpu / scale=demo (keys common to the four
# encoders), and for DGCNN its 4-NN graph (scale/point_encoder/laptop_dgcnn.yaml; the other encoders have no k).
defaults:
  - optional /scale/point_encoder@_global_: laptop_${model/point_encoder}
model:
  point_encoder:
    embedding_channels: 256   # global vector 2 x 256 = 512 (= the tile's SAFA vector, as model=add needs)
    per_point_channels: 64
    per_point_hidden: 128
