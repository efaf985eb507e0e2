"""World -> dataset folder in the published 2.5D-map layout (resumable, with a manifest)."""
