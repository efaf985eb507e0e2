# No callbacks: no checkpoints (geoloc-train then tests the final weights).
