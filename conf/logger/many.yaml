# CSV, TensorBoard and Weights & Biases (offline) together.
defaults:
  - csv
  - tensorboard
  - wandb
