# geoloc-localize: where were these panoramas taken? (geoloc/apps/localize.py)
#   geoloc-localize ckpt_path=<file.ckpt> dataset_dir=<folder> queries=<panorama file or folder> [area=<name>] [top_k=5]
#   geoloc-localize ckpt_path=<file.ckpt> dataset_dir=<folder> queries=<folder or [a.jpg,b.jpg]> sequence=true
# Ranks the locations of one area of the dataset for each query panorama by the similarity of their map
# embeddings, prints the top-k (pano id, lat/lon, similarity), and writes into the run folder
# localize.json, localize.csv and candidates/<query>.png (the candidates on the area's map). A query file
# named <pano_id>.jpg of the area has its true location marked. The map embeddings come from the same
# cache as geoloc-eval (exported there once per checkpoint, dataset and area).
defaults:
  - data: generated
  - paths: default
  - extras: default
  - hydra: default
  - _self_
  - experiment: null
  - optional local: default

task_name: localize
ckpt_path: null
# The dataset folder whose locations are ranked; null: data.root, else the checkpoint's training dataset.
dataset_dir: null
# A panorama image file, or a folder of them (jpg, png, ...).
queries: null
# The area whose locations are ranked; null: the dataset's first test area.
area: null
top_k: 5
# The queries are consecutive panoramas along one route (a folder sorted by name, or a list of files in route
# order): localise the route step by step with both searches on the area's street graph (localize.json's route,
# route_figure/). route_dim: PCA size of the search (geoloc-eval's 16); culling: the paper's search's; the HMM's
# temperature (in units of the area's median map-to-nearest-query distance), culling and Sinkhorn rounds as in
# conf/eval.yaml.
sequence: false
route_dim: 16
culling: 50
min_candidates: 100
overlap: 5
hmm_temperature: 0.11
hmm_culling: 50
hmm_sinkhorn: 1
# Recompute the area's cached embeddings even when they were exported with another checkpoint or data config.
overwrite: false
device: auto
progress: true
figures: true
# As in conf/eval.yaml: the data settings taken from the checkpoint.
checkpoint_data: [panorama_size, tile_size, modalities, sampling, categories, seed]

# Must match conf/eval.yaml's, so that both apps share the exported embedding files.
evaluation:
  routes:
    draw: true
    count: 500
    length: 40
    seed: 0
  cache_dir: ${paths.output_root}/eval/cache/${geoloc_path_key:${ckpt_path}}/${geoloc_path_key:${data.root}}

data:
  test_areas: null
  num_workers: 4

extras:
  print_config: false

hydra:
  # --help starts with what the app does and an example (the rest: conf/hydra/default.yaml)
  help:
    header: |-
      geoloc-localize: rank the locations of one area of a dataset for query panoramas with a trained checkpoint
      and print the top-k (pano id, lat/lon, similarity) of each query.
      Example: geoloc-localize ckpt_path=outputs/train/synthetic-seed0/default/base/checkpoints/best.ckpt dataset_dir=outputs/datasets/synthetic queries=my_panoramas/ top_k=5
  run:
    dir: ${paths.output_root}/${task_name}/${geoloc_path_key:${ckpt_path}}/${geoloc_path_safe:${hydra:job.override_dirname}}
