# Farthest point sampling (fpsample), random start in training, seeded per sample in evaluation.
method: farthest
num_points: 1024   # the paper's choice; 256, 512, 2048 in its sampling study
quick: true        # fpsample's bucket FPS: the same points as vanilla FPS, ~10x faster
