defaults:
  - model_checkpoint
  - last_checkpoint
  - rng_state
  - progress_bar
  - model_summary
  - _self_
