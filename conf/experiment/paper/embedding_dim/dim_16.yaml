# @package _global_
# Table dimension (Top-1 recall, three test areas), row "16": evaluation only, single-image retrieval on a 16-D PCA
# fitted on each area's map embeddings.
evaluation:
  retrieval_dim: 16

paper_row: '16'
