# @package _global_
# Table dimension (Top-1 recall, three test areas), row "64": evaluation only, single-image retrieval on a 64-D PCA
# fitted on each area's map embeddings.
evaluation:
  retrieval_dim: 64

paper_row: '64'
