# No augmentation: training views are the normalised inputs (points still sampled at random).
panorama:
  yaw_shift_deg: 0.0
  color_jitter: null
  erasing: null
  noise_std: 0.0
tile:
  erasing: null
  noise_std: 0.0
points:
  shuffle: false
  jitter_sigma_m: 0.0
  jitter_clip_m: null
  remove_fraction: null
