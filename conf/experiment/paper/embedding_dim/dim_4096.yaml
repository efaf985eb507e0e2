# @package _global_
# Table dimension (Top-1 recall, three test areas), row "4096": evaluation only, the full embedding without PCA
# (4096-D at scale=paper, model.embedding_dim at other scales).
evaluation:
  retrieval_dim: null

paper_row: '4096'
