# @package _global_
# Table dimension (Top-1 recall, three test areas), row "32": evaluation only, single-image retrieval on a 32-D PCA
# fitted on each area's map embeddings.
evaluation:
  retrieval_dim: 32

paper_row: '32'
