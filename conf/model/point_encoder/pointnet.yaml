# PointNet: Conv1d 3-64-64-64-128-E (no bias, BN + ReLU). 283,456 parameters at E = 2048.
_target_: geoloc.models.point_encoders.pointnet.PointNet
_partial_: true   # the model adds semantic_labels and the form (global or per-point)
# E: channels of the feature volume; the global vector is max || avg = 2E.
embedding_channels: 2048
# Per-point form (point-level fusion): Conv1d E -> hidden + BN + LeakyReLU + Dropout + Conv1d -> channels.
per_point_channels: 512
per_point_hidden: 1024
dropout: 0.5
