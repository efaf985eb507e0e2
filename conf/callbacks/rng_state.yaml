# torch / numpy / python generator states of every rank in each checkpoint, restored on resume.
rng_state:
  _target_: geoloc.training.callbacks.RngState
