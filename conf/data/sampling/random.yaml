# Random point sampling: N distinct points drawn uniformly from the crop.
method: random
num_points: 1024
quick: true
