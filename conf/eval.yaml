# geoloc-eval: evaluate a checkpoint on a dataset's test areas (geoloc/apps/eval.py).
#   geoloc-eval ckpt_path=<file.ckpt> dataset_dir=<folder> [data.test_areas=[a,b]] [complexity=true] [overwrite=true]
#   geoloc-eval ckpt_path=<file.ckpt> data=published data.root=<datasets folder>
#   geoloc-eval -m ckpt_path=<file.ckpt> dataset_dir=<folder> evaluation.retrieval_dim=16,32,64,128,null
#   geoloc-eval -m ckpt_path=<file.ckpt> dataset_dir=<folder> evaluation.culling=50,100
# The dataset need not be the one the checkpoint was trained on (a new city works). Each test area's
# query and map embeddings are exported once into evaluation.cache_dir (an embedding file per area, with
# its street graph and routes) and every number is computed from those files; a rerun reuses them, and
# a rerun with another checkpoint or data config is refused unless overwrite=true.
# The run folder gets metrics.json, metrics.md and figures/*.png (also sent to the logger).
defaults:
  - data: generated
  - logger: csv
  - paths: default
  - extras: default
  - hydra: default
  - _self_
  - experiment: null
  # a sweeps/<name>.yaml multirun (geoloc-eval -m sweep=<name> ckpt_path=...): its params and output folder
  - sweep: null
  - optional local: default

task_name: eval
# The checkpoint to evaluate (written by geoloc-train); required.
ckpt_path: null
# The dataset folder; null: data.root (data=published data.root=<folder>), else the checkpoint's training dataset.
dataset_dir: null
# Recompute the cached embeddings even when they were exported with another checkpoint or data config.
overwrite: false
# Evaluate retrieval and routes on the test areas (false with complexity=true: complexity only).
evaluate: true
# Also measure the model's complexity (params, size, median ms per query, peak memory) into metrics.json.
complexity: false
complexity_options:
  batch_size: 1      # the paper's table is at batch 1
  warmup: 5
  repeats: 20
# auto: cuda when a GPU is present, else cpu (for the export and the complexity measure).
device: auto
# Shown in metrics.json as config_name; null: model=<the checkpoint's model name>.
config_name: null
# What geoloc-eval returns to sweepers: the mean over areas of this headline metric (recall@1, recall@1%, ...,
# or route@<step> for the headline route accuracy at that step).
optimized_metric: recall@1
progress: true

# Data settings taken from the checkpoint (what the model was trained with), whatever data.* says:
# panorama and tile sizes, modalities, point sampling, categories, and the seed of the evaluation draws.
# Take a key out of this list to set it with data.<key> instead.
checkpoint_data: [panorama_size, tile_size, modalities, sampling, categories, seed]

evaluation:
  # Headline retrieval (metrics.json's recall@1/5/10/1%): PCA to this size fitted on the area's map
  # embeddings (the paper's 128); null = the full embeddings. Sweep it for a PCA table:
  #   -m evaluation.retrieval_dim=16,32,64,128,null
  retrieval_dim: 128
  # Further PCA sizes reported in one run (metrics.json areas.<area>.retrieval.pca<d>); a list or one value.
  pca_dims: [16, 32, 64, 128]
  # Route localisation runs on PCA-16 embeddings (the paper's).
  route_dim: 16
  # % of candidate routes kept per step while more than min_candidates remain; a list or one value
  # (a sweep: -m evaluation.culling=50,100). The first is the headline route_accuracy. 100 is the
  # published "no culling" (its arithmetic can drop the single worst route); null never culls.
  culling: [50, 100]
  min_candidates: 100
  # A route is localised at step t when the top route's last min(overlap, t) nodes are the truth's.
  overlap: 5
  # The route search of the headline route_accuracy (geoloc/evaluation/route_method.py): paper (the authors',
  # with the culling settings above) or hmm (beyond the paper: a forward filter over windows of the street
  # graph, reported as the variant `hmm` beside the paper's). hmm.temperature is in units of the area's median
  # distance from a map to its nearest query; 0.11 maximises the routes' evidence, no labels read (fitted by
  # `geoloc-routes calibrate=true` on the published Union Square files: 0.113 / 0.108 / 0.107). window: states
  # are the last `window` nodes (null: overlap); culling: % of windows kept per step (null: none). sinkhorn:
  # balancing iterations of the emission kernel after the inverted softmax (0: none); 1 chosen without labels:
  # it raises the routes' mean log evidence on all three published files (docs/performance.md).
  route:
    method: paper
    hmm:
      temperature: 0.11
      window: null
      culling: 50.0
      sinkhorn: 1
  recall_ks: [1, 5, 10]
  # top-percent recall: k = ceil(N * percent / 100) (1 % of 5,000 maps is 50)
  percent: 1.0
  # curves in metrics.json and the figures: recall@k for k = 1..curve_max_k, top-k % up to curve_max_percent
  curve_max_k: 20
  curve_max_percent: 5.0
  # FAISS search: flat (exact) or ivfpq (nlist cells, m sub-quantizers of nbits bits, nprobe cells searched)
  search:
    kind: flat
    nlist: null
    m: 16
    nbits: 8
    nprobe: 16
    train_size: null
    seed: 0
  # Areas without routes/<area>.npz (the published release): count walks of length steps drawn on the
  # links.txt graph with this seed (draw=false: such an area is an error).
  routes:
    draw: true
    count: 500
    length: 40
    seed: 0
  # The exported embedding files of this checkpoint on this dataset (<area>.npz + <area>.json key).
  cache_dir: ${paths.output_root}/eval/cache/${geoloc_path_key:${ckpt_path}}/${geoloc_path_key:${data.root}}

# Draw both route searches (paper with the first culling, hmm) along route figure_route of each area, step by
# step, into figures/route_search/<area>/ (PNG per step, route.gif, steps.json); figure_steps: how many (null: all).
figure: false
figure_route: 0
figure_steps: null

figures:
  enabled: true
  # queries shown in the retrieval figure of each area, and the maps retrieved for each
  examples: 4
  top_k: 5

data:
  # the checkpoint's training areas are irrelevant here; test_areas null = the dataset's test areas
  test_areas: null
  num_workers: 4

# Runs of different checkpoints or datasets get different folders:
# outputs/eval/<checkpoint>/<dataset>/<overrides>/ and outputs/eval/multirun/<checkpoint>/<sweep>/<job>_<overrides>/
hydra:
  # --help starts with what the app does and an example (the rest: conf/hydra/default.yaml)
  help:
    header: |-
      geoloc-eval: evaluate a checkpoint on a dataset's test areas (recall@1/5/10/1 % at each PCA size, route
      localisation with and without culling, figures); each area's embeddings are exported once and reused.
      Example: geoloc-eval ckpt_path=outputs/train/synthetic-seed0/default/base/checkpoints/best.ckpt dataset_dir=outputs/datasets/synthetic-seed0
  run:
    dir: ${paths.output_root}/${task_name}/${geoloc_path_key:${ckpt_path}}/${geoloc_path_key:${data.root}}/${geoloc_path_safe:${hydra:job.override_dirname}}
  sweep:
    # resolved before any job exists (no ${hydra:...} resolver then): the hydra node is read directly
    dir: ${paths.output_root}/${task_name}/multirun/${geoloc_path_key:${ckpt_path}}/${geoloc_sweep_name:${oc.select:sweep_name,null},${hydra.runtime.choices.experiment}}
