#!/usr/bin/env bash
# Every sweep of the paper (and the heights sweep beyond it) on this machine, resumable, then the results page.
#
#   nohup benchmarks/run_sweeps.sh > outputs/run_sweeps.log 2>&1 &      # all of it, in the background (~14 h here)
#   benchmarks/run_sweeps.sh --only "fusion heights" --jobs 2             # some sweeps
#   benchmarks/run_sweeps.sh --dry-run                                    # print the commands only
#
# Each training sweep is one `geoloc-train -m sweep=<name> scale=<scale>` with `hydra/launcher=joblib`,
# --jobs jobs side by side (default 2, a core each: OMP_NUM_THREADS=1), seeds 0,1,2 for the sweeps whose paper
# differences are under ~3 top-1 points (fusion, encoders, semantic_label), one seed for the others; then the
# evaluation-only sweeps (embedding_dim, culling) on the fusion sweep's Pixel-to-Point* checkpoint (seed 0), one
# job at a time (they share its cached embeddings).
# Killed or stopped, the same command resumes: a sweep whose jobs all wrote metrics.json at this scale is
# skipped, any other reruns with ckpt_path=last (each job resumes its own last checkpoint; a finished job of
# it is only tested again). Each run of a sweep appends its wall time to <sweep folder>/wall_time.json, and
# after each sweep `geoloc-report --all <out> --out docs/results` rewrites docs/results.md.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-.venv/bin/python}
SCALE=laptop
JOBS=2
OUT=outputs
RESULTS=docs/results
DRY=0
SEEDED=" fusion encoders semantic_label "
# fusion first: its Pixel-to-Point* checkpoint feeds the evaluation-only sweeps
ORDER="fusion embedding_dim culling heights semantic_label encoders aggregation_polar optimizer single_vs_multi"
ORDER="$ORDER categories complexity points sampling"
ONLY=$ORDER

while [ $# -gt 0 ]; do
  case $1 in
    --scale) SCALE=$2; shift 2 ;;
    --jobs) JOBS=$2; shift 2 ;;
    --out) OUT=$2; shift 2 ;;
    --results) RESULTS=$2; shift 2 ;;
    --only) ONLY=$2; shift 2 ;;
    --dry-run) DRY=1; shift ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) echo "run_sweeps.sh: error: unknown option $1 (--scale, --jobs, --out, --results, --only, --dry-run)" >&2
       exit 2 ;;
  esac
done
for name in $ONLY; do
  case " $ORDER " in
    *" $name "*) ;;
    *) echo "run_sweeps.sh: error: no sweep '$name' (one of: $ORDER)" >&2; exit 2 ;;
  esac
done
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONUNBUFFERED=1 WANDB_MODE=offline

say() { echo "[$(date '+%F %T')] $*"; }

# 0 when the sweep folder $1 was last run at this scale and every job it expects wrote metrics.json
complete() {
  [ -f "$1/multirun.yaml" ] || return 1
  "$PY" - "$1" "$SCALE" <<'PYTHON'
import sys
from omegaconf import OmegaConf
from geoloc.report.collect import collect_sweep
folder, scale = sys.argv[1:]
command = [str(o) for o in OmegaConf.load(f"{folder}/multirun.yaml").hydra.overrides.task]
# a training sweep names its scale; an evaluation sweep's checkpoint folder does (...,scale=<scale>,seed=0/...)
at_scale = f"scale={scale}" in command or any(o.startswith("ckpt_path=") and f"scale={scale}," in o for o in command)
sweep = collect_sweep(folder)
sys.exit(0 if at_scale and sweep.jobs and not sweep.problems else 1)
PYTHON
}

# record <folder> <started> <ended> <exit code> <command...>: appended to <folder>/wall_time.json
record() {
  "$PY" - "$@" <<'PYTHON'
import json, socket, sys
from pathlib import Path
folder, started, ended, code, *command = sys.argv[1:]
path = Path(folder) / "wall_time.json"
data = json.loads(path.read_text()) if path.is_file() else {"runs": []}
data["runs"].append({"started": float(started), "ended": float(ended), "seconds": float(ended) - float(started),
                     "exit_code": int(code), "host": socket.gethostname(), "command": " ".join(command)})
path.write_text(json.dumps(data, indent=2) + "\n")
PYTHON
}

timed() {  # timed <command...>: sets START, END and CODE; a failure is logged and the sweeps go on
  say "$*"
  START=$(date +%s.%N); CODE=0
  if [ $DRY = 0 ]; then "$@" || CODE=$?; fi
  END=$(date +%s.%N)
  if [ "$CODE" != 0 ]; then say "exit code $CODE: some jobs failed (listed on the results page); going on"; fi
}

eval_folder() {  # the folder geoloc-eval names for sweep $1 on the checkpoint: <run>.best-<hash>/<sweep>
  find "$OUT/eval/multirun" -mindepth 2 -maxdepth 2 -type d -name "$1" \
       -path "*/5_pixel_to_point_upsampled,scale=$SCALE,seed=0.*" 2>/dev/null | head -n 1 || true
}

checkpoint="$OUT/train/multirun/fusion/5_pixel_to_point_upsampled,scale=$SCALE,seed=0/checkpoints/best.ckpt"
if [ $DRY = 0 ]; then "$PY" -m geoloc.apps.prepare; fi  # the default synthetic city, once, before side-by-side jobs
for name in $ORDER; do
  case " $ONLY " in *" $name "*) ;; *) continue ;; esac
  case $name in
    embedding_dim|culling)
      if [ $DRY = 0 ] && [ ! -f "$checkpoint" ]; then
        say "$name: no checkpoint $checkpoint yet (the fusion sweep's): skipped"; continue
      fi
      folder=$(eval_folder "$name")
      if [ -n "$folder" ] && complete "$folder"; then say "$name: complete ($folder)"; continue; fi
      # one job at a time: the first exports the checkpoint's embeddings into geoloc-eval's cache, the others read
      # them (side by side they would all export); the checkpoint quoted: its folder's commas would make a multirun
      command=("$PY" -m geoloc.apps.eval -m "sweep=$name" "ckpt_path='$checkpoint'" "paths.output_root=$OUT")
      timed "${command[@]}"
      folder=$(eval_folder "$name") ;;
    *)
      folder="$OUT/train/multirun/$name"
      if complete "$folder"; then say "$name: complete ($folder)"; continue; fi
      seeds=()
      case $SEEDED in *" $name "*) seeds=(seed=0,1,2) ;; esac
      command=("$PY" -m geoloc.apps.train -m "sweep=$name" "scale=$SCALE" "${seeds[@]}" ckpt_path=last
               hydra/launcher=joblib "hydra.launcher.n_jobs=$JOBS" "paths.output_root=$OUT")
      timed "${command[@]}" ;;
  esac
  [ $DRY = 1 ] && continue
  if [ -n "$folder" ] && [ -d "$folder" ]; then record "$folder" "$START" "$END" "$CODE" "${command[@]}"; fi
  "$PY" -m geoloc.apps.report --all "$OUT" --out "$RESULTS" print=false || say "geoloc-report failed; going on"
done
say "done: $RESULTS.md"
