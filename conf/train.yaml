# geoloc-train: fit, validate every epoch, test the best checkpoint, write metrics.json.
#   geoloc-train dataset_dir=<folder> model=pixel_to_point [scale=cpu] [trainer.max_epochs=<n>] [seed=<n>]
# Without dataset_dir the default synthetic city is prepared first (conf/prepare.yaml) and used.
# Resume a killed run with the same command plus ckpt_path=last.
defaults:
  - data: generated
  - model: pixel_to_point
  - callbacks: default
  - logger: csv
  - trainer: default
  - paths: default
  - extras: default
  - hydra: default
  - optimizer: asam
  - scale: paper
  # per-model deltas of a scale (point-encoder widths), where the model has any
  - optional scale/model: ${scale}_${model}
  - _self_
  - experiment: null
  # a sweeps/<name>.yaml multirun (geoloc-train -m sweep=<name>): its sweeper params and output folder
  - sweep: null
  # an Optuna search (conf/hparams_search/<name>.yaml): geoloc-train hparams_search=safa_pol_optuna
  - hparams_search: null
  - optional local: default
  - debug: null

task_name: train
# The dataset folder (published layout); null: the default synthetic city, prepared if missing.
dataset_dir: null
# Overrides of conf/prepare.yaml for that default city (e.g. [world.extent_m=800]).
prepare_overrides: []
seed: 0
# null: a fresh run (refused when the run folder already holds checkpoints, unless overwrite=true);
# last: resume the run folder's last checkpoint (or start when there is none); or a checkpoint path.
ckpt_path: null
overwrite: false
train: true
test: true
# What the sweepers optimise (the value geoloc-train returns): the best validation top-1 by default.
optimized_metric: val/recall@1
# Shown in metrics.json as config_name; null: the experiment's name, else model=<choice>.
config_name: null
# Free labels of the run (tags=[baseline,cityA]): recorded in metrics.json and given to the loggers (wandb tags,
# TensorBoard and CSV hparams).
tags: []

# The paper's loss: three symmetric InfoNCE terms (cosine similarity / temperature), weights 1, 1, 1.
loss:
  temperature: 0.07
  weight_pano: 1.0
  weight_map: 1.0
  weight_cross: 1.0
  # Beyond the paper (off): negatives from every DDP rank; negatives closer than r metres left out.
  gather_distributed: false
  neighbour_radius_m: 0.0
  # Beyond the paper (off): label smoothing eps of each InfoNCE target (over the keys left in); a learnable
  # temperature (log 1/tau from `temperature`, clamped to [temperature_min, temperature_max], its own optimiser
  # group without weight decay at temperature_lr, null: optimizer.lr).
  label_smoothing: 0.0
  learnable_temperature: false
  temperature_min: 0.01
  temperature_max: 1.0
  temperature_lr: null

# Cosine annealing to 0, stepped once per epoch; T_max null = trainer.max_epochs.
scheduler:
  _target_: torch.optim.lr_scheduler.CosineAnnealingLR
  _partial_: true
  T_max: null
  eta_min: 0.0
  # A linear warm-up before it (geoloc/training/warmup.py), off by default: over `epochs` epochs (the cosine
  # then spans the remaining ones) or the first `steps` optimiser steps, from start_factor x lr up to lr.
  warmup:
    epochs: 0
    steps: 0
    start_factor: 0.0

# Weights only from another run (a geoloc checkpoint or a plain state dict), matched by name and shape; a fresh
# optimiser, schedule and epoch count. The table of what was loaded goes to <run>/init_from.md (and .json).
# init_strict=true refuses any key that is not loaded (new, shape-mismatched or ignored).
init_from: null
init_strict: false
# Fine-tuning controls (geoloc/training/finetune.py): branches frozen (no gradient, batch norm kept in eval
# mode), and per-branch multiples of optimizer.lr. Branches: panorama, tile, point, fusion.
finetune:
  freeze: []
  lr_scale:
    panorama: 1.0
    tile: 1.0
    point: 1.0
    fusion: 1.0

# Test-time evaluation (geoloc.evaluation): PCA sizes, culling, recall ks.
evaluation:
  retrieval_dim: 128
  route_dim: 16
  culling: 50.0          # % of candidate routes kept per step while more than min_candidates remain (null: none)
  min_candidates: 100
  # The route search of the headline route accuracy (geoloc/evaluation/route_method.py): paper (the authors')
  # or hmm (beyond the paper: a forward filter; temperature fitted without labels, see conf/eval.yaml).
  route:
    method: paper
    hmm:
      temperature: 0.11
      window: null
      culling: 50.0
      sinkhorn: 1
  recall_ks: [1, 5, 10]
  export_embeddings: true

# The data module feeds the sizes the model expects.
data:
  panorama_size: ${model.panorama_size}
  tile_size: ${model.tile_size}

hydra:
  # A run folder per dataset: outputs/train/<dataset name>-<digest8>/<experiment>/<overrides> (geoloc/naming.py
  # train_dataset_folder), so one command on two datasets never shares (or resumes) a run.
  run:
    dir: ${paths.output_root}/${task_name}/${geoloc_train_dataset:${oc.select:dataset_dir,null},${oc.select:data.root,null},${oc.select:prepare_overrides,null}}/${geoloc_run_name:${hydra:runtime.choices.experiment},${hydra:job.override_dirname}}
  # --help starts with what the app does and an example (the rest: conf/hydra/default.yaml)
  help:
    header: |-
      geoloc-train: fit a model, validate it every epoch, test its best checkpoint on the test areas, write
      metrics.json; without dataset_dir the default synthetic city is prepared first; ckpt_path=last resumes.
      Example: geoloc-train dataset_dir=outputs/datasets/synthetic model=pixel_to_point scale=cpu trainer.max_epochs=5
