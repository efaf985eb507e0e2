# geoloc-routes: route localisation and a retrieval summary on one embedding file (.npz).
#   geoloc-routes embeddings=<file.npz> culling=50|100 [method=paper|hmm] [pca_dim=16] [routes=<routes.npz>]
#   geoloc-routes embeddings=<file.npz> figure=true [figure_route=0] [figure_steps=10]
defaults:
  - paths: default
  - hydra: default
  - _self_
  - experiment: null
  - optional local: default

task_name: routes
# Runs on different embedding files get different folders: outputs/routes/<file stem>/<overrides>/.
hydra:
  # --help starts with what the app does and an example (the rest: conf/hydra/default.yaml)
  help:
    header: |-
      geoloc-routes: route localisation (accuracy by step, with or without culling) and a retrieval summary on
      one embedding file (.npz), such as the authors' published ones.
      Example: geoloc-routes embeddings=outputs/train/synthetic-seed0/default/base/embeddings/test_grid.npz culling=50
  run:
    dir: ${paths.output_root}/${task_name}/${geoloc_file_stem:${embeddings}}/${geoloc_path_safe:${hydra:job.override_dirname}}
# The embedding file (geoloc/evaluation/embeddings.py): written by geoloc-eval, or the authors' published ones.
embeddings: null
# Percentage of candidate routes kept per step while more than min_candidates remain. 100 follows the
# published arithmetic floor(n / 100 * 100) (which can drop the single worst route); null never culls.
culling: 50
min_candidates: 100
# A route is localised at step t when the top route's last min(overlap, t) nodes are the truth's.
overlap: 5
# The route search (geoloc/evaluation/route_method.py): paper (the authors', with culling above) or hmm (beyond
# the paper: a forward filter over windows of the street graph). hmm.temperature is in units of the area's
# median distance from a map to its nearest query; 0.11 maximises the routes' evidence without labels
# (calibrate=true on the published Union Square files: 0.113 / 0.108 / 0.107). window: states are the last
# `window` nodes (null: overlap); culling: % of windows kept per step (null: none). sinkhorn: balancing
# iterations of the emission kernel after the inverted softmax (0: none); 1 chosen without labels: it raises
# the routes' mean log evidence on all three published files (docs/performance.md).
method: paper
hmm:
  temperature: 0.11
  window: null
  culling: 50.0
  sinkhorn: 1
# Fit hmm.temperature on this file's routes instead (no labels read): writes calibration.json, prints the value.
calibrate: false
# PCA to this many dimensions, fitted on the file's map embeddings (null: as stored; published files are 16-D).
pca_dim: null
# Routes searched: null = the file's test_routes, or a .npz holding test_routes (a dataset's routes/<area>.npz) or an .npy (R, T).
routes: null
retrieval:
  ks: [1, 5, 10]
  # top-k % figure: k = ceil(N * percent / 100); the curve is drawn up to curve_max_percent.
  percent: 1.0
  curve_max_percent: 1.0
# FAISS search: kind flat (exact) or ivfpq (nlist cells, m sub-quantizers of nbits bits, nprobe cells searched).
search:
  kind: flat
  nlist: null
  m: 16
  nbits: 8
  nprobe: 16
  train_size: null
  seed: 0
figures: true
# Draw both searches (paper, hmm) along one route step by step into route_figure/ (PNG per step, route.gif,
# steps.json): figure_route is the route's index among the routes searched, figure_steps how many steps (null: all).
figure: false
figure_route: 0
figure_steps: null
progress: true
