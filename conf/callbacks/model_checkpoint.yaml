# The best epoch by validation top-1 on the full embeddings (how the paper picks its model):
# <run folder>/checkpoints/best.ckpt, tested at the end of geoloc-train.
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: best
  monitor: val/recall@1
  mode: max
  save_top_k: 1
  save_last: false
  auto_insert_metric_name: false
  save_on_train_epoch_end: false
