# Not in the default set (the paper trains a fixed number of epochs); add it with
#   geoloc-train 'callbacks=[default,early_stopping]'
early_stopping:
  _target_: lightning.pytorch.callbacks.EarlyStopping
  monitor: val/recall@1
  mode: max
  patience: 10
  min_delta: 0.0
