# DGCNN: four EdgeConv layers (64, 64, 128, 256) on k-NN graphs rebuilt in feature space, concat -> E.
# 1,144,192 parameters at E = 2048.
_target_: geoloc.models.point_encoders.dgcnn.DGCNN
_partial_: true   # the model adds semantic_labels and the form (global or per-point)
k: 20
# Widths of the four EdgeConv layers (the paper's).
edge_widths: [64, 64, 128, 256]
# E: channels of the feature volume; the global vector is max || avg = 2E.
embedding_channels: 2048
# Per-point form (point-level fusion): Conv1d E -> hidden + BN + LeakyReLU + Dropout + Conv1d -> channels.
per_point_channels: 512
per_point_hidden: 1024
dropout: 0.5
