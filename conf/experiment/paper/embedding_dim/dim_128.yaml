# @package _global_
# Table dimension (Top-1 recall, three test areas), row "128": evaluation only, single-image retrieval on a 128-D PCA
# fitted on each area's map embeddings.
evaluation:
  retrieval_dim: 128

paper_row: '128'
