"""Fixed-budget comparison of training recipes: the same core-minutes each, side by side on one machine.

    .venv/bin/python benchmarks/fixed_budget.py --budget-min 12 \\
        --recipe "today:" --recipe "smooth: loss.label_smoothing=0.1" [--recipe ...] \\
        [--experiment demo/pixel_to_point] [--dataset-dir DIR] [--threads 1] [--out DIR] [--common OVERRIDE ...]
    .venv/bin/python benchmarks/fixed_budget.py --recipes-file recipes.yaml ...   # {name: [override, ...]}

Each recipe is a list of Hydra overrides of ``geoloc-train experiment=<experiment>`` (a recipe may name its
own ``experiment=``). All recipes start at once, each process on ``--threads`` cores (``OMP_NUM_THREADS``;
pinned to its own cores with ``sched_setaffinity`` when the machine has enough, so no recipe waits on
another's threads), and each fits for ``--budget-min`` minutes of wall clock (Lightning's
``trainer.max_time``, validation included), i.e. ``budget x threads`` core-minutes; then geoloc-train tests
its best checkpoint on the test areas. The recipe sets its epoch count as usual (``trainer.max_epochs``, which
also sizes the cosine schedule); the table says how many epochs the budget let it finish. The figure of merit
is the difference (points) and ratio of each recipe to the first, measured in the same run on the same
machine: the absolute numbers depend on the processor, the comparison much less.

Without ``--dataset-dir`` the default synthetic city is used (prepared first if missing, as ``make demo``
does). Writes ``<out>/fixed_budget.json`` and ``<out>/fixed_budget.md`` (validation top-1, test top-1 and
route top-1 at step ``--route-step`` per test area and their means); each recipe's run folder is
``<out>/<recipe>`` with its ``console.log``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from geoloc.apps.demo import epochs_done  # noqa: E402  (the CSV log's validation top-1 per finished epoch)
from geoloc.errors import InputError  # noqa: E402
from geoloc.training.precision import choose_precision  # noqa: E402


def parse_recipe(text: str) -> tuple[str, list[str]]:
    """``"name: ov1 ov2"`` -> (name, [ov1, ov2]) (shell quoting for overrides with spaces)."""
    name, sep, rest = text.partition(":")
    name = name.strip()
    if not sep or not name or any(c in name for c in "/ ="):
        raise InputError(f"--recipe {text!r}: expected 'name: override ...' with a plain name")
    return name, shlex.split(rest)


def load_recipes(args: argparse.Namespace) -> dict[str, list[str]]:
    recipes: dict[str, list[str]] = {}
    if args.recipes_file:
        import yaml

        path = Path(args.recipes_file)
        loaded = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        if not isinstance(loaded, dict) or not all(isinstance(v, (list, type(None))) for v in loaded.values()):
            raise InputError(f"{path}: expected a mapping of recipe name -> list of overrides")
        recipes.update({str(k): [str(o) for o in (v or [])] for k, v in loaded.items()})
    for text in args.recipe or []:
        name, overrides = parse_recipe(text)
        if name in recipes:
            raise InputError(f"--recipe {name}: given twice")
        recipes[name] = overrides
    if len(recipes) < 2:
        raise InputError("give at least two recipes (--recipe 'name: overrides' or --recipes-file), the first the "
                         "baseline the others are compared with")
    return recipes


def max_time(seconds: int) -> str:
    """Lightning's ``max_time`` string ``DD:HH:MM:SS`` of a number of seconds."""
    minutes, s = divmod(int(seconds), 60)
    hours, m = divmod(minutes, 60)
    days, h = divmod(hours, 24)
    return f"{days:02d}:{h:02d}:{m:02d}:{s:02d}"


def train_args(name: str, overrides: list[str], common: list[str], experiment: str, dataset: Path | None,
               run_dir: Path, budget_s: int, seed: int, precision: str | None = None) -> list[str]:
    """The geoloc-train command line of one recipe (``precision``: ``trainer.precision`` for all, before the
    recipe's own overrides)."""
    own_experiment = any(o.startswith("experiment=") for o in overrides)
    args = [] if own_experiment else [f"experiment={experiment}"]
    if precision:
        args.append(f"trainer.precision={precision}")
    if dataset is not None:
        args.append(f"dataset_dir='{dataset}'")
    args += [f"hydra.run.dir='{run_dir}'", f"seed={seed}", "overwrite=true", "extras.print_config=false",
             f"++trainer.max_time={max_time(budget_s)}", f"config_name={name}", *common, *overrides]
    return [sys.executable, "-m", "geoloc.apps.train", *args]


def cores_for(count: int, threads: int) -> list[set[int]] | None:
    """Disjoint core sets of ``threads`` cores for ``count`` processes, or None when the machine has too few."""
    try:
        available = sorted(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return None
    if len(available) < count * threads:
        return None
    return [set(available[i * threads:(i + 1) * threads]) for i in range(count)]


def best_validation(run_dir: Path) -> tuple[float | None, int]:
    """(best validation top-1 %, epochs finished) from a run's CSV log."""
    done = epochs_done(run_dir)
    return (max(done) if done else None), len(done)


def recipe_result(run_dir: Path, route_step: int) -> dict[str, Any]:
    """What one finished recipe reached: validation top-1, and per test area test top-1 and route top-1 at
    ``route_step`` (%), from its CSV log and metrics.json."""
    val, epochs = best_validation(run_dir)
    out: dict[str, Any] = {"val_top1": val, "epochs_done": epochs, "areas": {}}
    metrics = run_dir / "metrics.json"
    if metrics.is_file():
        areas = json.loads(metrics.read_text(encoding="utf-8"))["areas"]
        for area, m in areas.items():
            routes = m.get("route_accuracy") or []
            out["areas"][area] = {"top1": float(m["recall@1"]),
                                  "route": float(routes[route_step - 1]) if len(routes) >= route_step else None}
    values = list(out["areas"].values())
    for key in ("top1", "route"):
        got = [v[key] for v in values if v[key] is not None]
        out[f"mean_{key}"] = sum(got) / len(got) if got and len(got) == len(values) else None
    return out


def compare(results: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Each recipe against the first: differences (points) and ratios of every figure."""
    names = list(results)
    base = results[names[0]]

    def delta(a: float | None, b: float | None) -> dict[str, float | None]:
        if a is None or b is None:
            return {"diff": None, "ratio": None}
        return {"diff": a - b, "ratio": a / b if b else None}

    out = {}
    for name in names[1:]:
        r = results[name]
        entry = {"val_top1": delta(r["val_top1"], base["val_top1"]),
                 "mean_top1": delta(r["mean_top1"], base["mean_top1"]),
                 "mean_route": delta(r["mean_route"], base["mean_route"]), "areas": {}}
        for area, m in r["areas"].items():
            b = base["areas"].get(area, {})
            entry["areas"][area] = {"top1": delta(m["top1"], b.get("top1")), "route": delta(m["route"], b.get("route"))}
        out[name] = entry
    return out


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{v:.1f}"


def _delta(d: dict[str, float | None]) -> str:
    if d["diff"] is None:
        return "-"
    return f"{d['diff']:+.1f}" + (f" ({d['ratio']:.2f}x)" if d["ratio"] is not None else "")


def markdown(report: dict[str, Any]) -> str:
    """The two tables of the report: what each recipe reached, and each against the first."""
    results, step = report["results"], report["route_step"]
    areas = sorted({a for r in results.values() for a in r["areas"]})
    b = report["budget"]
    lines = [f"# Fixed-budget comparison ({report['date']})", "",
             f"Budget: {b['wall_min']:g} min of fitting per recipe x {b['threads']} thread(s) = "
             f"{b['core_min']:g} core-minutes; recipes side by side on {report['machine']}"
             + (" (each pinned to its own cores)" if report["pinned"] else "") + ".", "",
             f"Experiment `{report['experiment']}`, trainer.precision {report.get('precision', 'of the config')}; "
             f"common overrides: `{' '.join(report['common']) or 'none'}`.", "",
             "| recipe | overrides | epochs | val top-1 | " + " | ".join(
                 f"{a} top-1 | {a} route@{step}" for a in areas) + f" | mean top-1 | mean route@{step} |",
             "|---|---|---:|---:|" + "---:|---:|" * len(areas) + "---:|---:|"]
    for name, r in results.items():
        cells = [name, "`" + " ".join(report["recipes"][name]) + "`" if report["recipes"][name] else "(baseline)",
                 f"{r['epochs_done']}" + ("" if r["returncode"] == 0 else f" (exit {r['returncode']})"),
                 _pct(r["val_top1"])]
        cells += [x for a in areas for x in (_pct(r["areas"].get(a, {}).get("top1")),
                                             _pct(r["areas"].get(a, {}).get("route")))]
        cells += [_pct(r["mean_top1"]), _pct(r["mean_route"])]
        lines.append("| " + " | ".join(cells) + " |")
    first = next(iter(results))
    lines += ["", f"Against `{first}` (points, and ratio):", "",
              "| recipe | val top-1 | " + " | ".join(f"{a} top-1 | {a} route@{step}" for a in areas)
              + f" | mean top-1 | mean route@{step} |", "|---|---:|" + "---:|---:|" * len(areas) + "---:|---:|"]
    for name, c in report["comparison"].items():
        cells = [name, _delta(c["val_top1"])]
        cells += [x for a in areas for x in (_delta(c["areas"].get(a, {}).get("top1", {"diff": None})),
                                             _delta(c["areas"].get(a, {}).get("route", {"diff": None})))]
        cells += [_delta(c["mean_top1"]), _delta(c["mean_route"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n\nTop-1 and route accuracy in % (validation: the best epoch's).\n"


def prepare_default_city(out: Path) -> Path:
    """Prepare (or reuse) the default synthetic city once, before any recipe starts: left to each recipe's
    geoloc-train, two recipes would write the same dataset folder at once. Returns the dataset folder."""
    from hydra import compose, initialize_config_dir

    from geoloc.naming import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        dataset = Path(str(compose("prepare").dataset_dir)).resolve()
    cmd = [sys.executable, "-m", "geoloc.apps.prepare", f"dataset_dir='{dataset}'",
           f"hydra.run.dir='{out / 'prepare'}'"]
    print(f"[fixed-budget] preparing the default synthetic city in {dataset} (reused if complete)", flush=True)
    done = subprocess.run(cmd, cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    if done.returncode != 0:
        raise InputError(f"geoloc-prepare of the default synthetic city failed (exit status {done.returncode})")
    return dataset


def run(args: argparse.Namespace) -> dict[str, Any]:
    recipes = load_recipes(args)
    out = Path(args.out or REPO / "outputs" / "fixed_budget" / datetime.now().strftime("%Y%m%d-%H%M%S")).resolve()
    out.mkdir(parents=True, exist_ok=True)
    dataset = Path(args.dataset_dir).expanduser().resolve() if args.dataset_dir else None
    if dataset is not None and not (dataset / "manifest.json").is_file():
        raise InputError(f"--dataset-dir {dataset}: no manifest.json (geoloc-prepare writes one)")
    if dataset is None:
        dataset = prepare_default_city(out)
    budget_s = max(1, round(args.budget_min * 60))
    cores = cores_for(len(recipes), args.threads) if args.pin != "never" else None
    if args.pin == "always" and cores is None:
        raise InputError(f"--pin always: {len(recipes)} recipes x {args.threads} threads need more cores than the "
                         f"{os.cpu_count()} here")
    # as make demo chooses: bf16 autocast only where the processor runs it fast (it halves a CPU's speed elsewhere)
    precision = choose_precision(args.precision)
    print(f"[fixed-budget] trainer.precision={precision}", flush=True)
    jobs: dict[str, dict[str, Any]] = {}
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": str(args.threads),
           "MKL_NUM_THREADS": str(args.threads)}
    for i, (name, overrides) in enumerate(recipes.items()):
        run_dir = out / name
        run_dir.mkdir(parents=True, exist_ok=True)
        cmd = train_args(name, overrides, list(args.common or []), args.experiment, dataset, run_dir, budget_s,
                         args.seed, precision)
        console = (run_dir / "console.log").open("w", encoding="utf-8")
        affinity = cores[i] if cores else None
        process = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=console, stderr=subprocess.STDOUT,
                                   preexec_fn=(lambda a=affinity: os.sched_setaffinity(0, a)) if affinity else None)
        jobs[name] = {"process": process, "console": console, "run_dir": run_dir, "cmd": cmd, "start": time.time(),
                      "cores": sorted(affinity) if affinity else None}
        print(f"[fixed-budget] {name}: started" + (f" on core(s) {sorted(affinity)}" if affinity else "")
              + f"; output in {run_dir / 'console.log'}", flush=True)
    from tqdm import tqdm

    try:
        with tqdm(total=len(jobs), desc=f"recipes ({args.budget_min:g} min budget each)", unit="recipe",
                  mininterval=10.0) as bar:
            running = set(jobs)
            while running:
                time.sleep(args.poll_s)
                for name in sorted(running):
                    job = jobs[name]
                    if job["process"].poll() is not None:
                        job["seconds"] = round(time.time() - job["start"], 1)
                        job["console"].close()
                        running.discard(name)
                        bar.update(1)
                epochs = {n: best_validation(jobs[n]["run_dir"])[1] for n in jobs}
                bar.set_postfix_str(", ".join(f"{n} {e} ep" for n, e in epochs.items()), refresh=False)
    except BaseException:
        for job in jobs.values():
            if job["process"].poll() is None:
                job["process"].terminate()
        raise

    results = {}
    for name, job in jobs.items():
        r = recipe_result(job["run_dir"], args.route_step)
        r.update(returncode=job["process"].returncode, seconds=job["seconds"], cores=job["cores"])
        results[name] = r
        if r["returncode"] != 0:
            print(f"[fixed-budget] {name}: geoloc-train failed (exit {r['returncode']}); see "
                  f"{job['run_dir'] / 'console.log'}", file=sys.stderr)
    try:
        load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        load = "unknown"
    import torch

    report = {
        "date": datetime.now().isoformat(timespec="seconds"),
        "machine": f"{platform.node()}, {os.cpu_count()} CPUs ({platform.processor() or platform.machine()}), "
                   f"torch {torch.__version__}, load average {load} at the end",
        "experiment": args.experiment, "common": list(args.common or []), "recipes": recipes,
        "precision": precision,
        "budget": {"wall_min": args.budget_min, "threads": args.threads, "core_min": args.budget_min * args.threads},
        "pinned": cores is not None, "route_step": args.route_step, "results": results,
        "comparison": compare(results),
        "commands": {name: " ".join(shlex.quote(c) for c in job["cmd"]) for name, job in jobs.items()},
    }
    (out / "fixed_budget.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    (out / "fixed_budget.md").write_text(markdown(report), encoding="utf-8")
    print(markdown(report))
    print(f"[fixed-budget] written {out / 'fixed_budget.json'} and {out / 'fixed_budget.md'}")
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget-min", type=float, required=True, help="minutes of fitting per recipe (wall clock)")
    parser.add_argument("--recipe", action="append", help="'name: override ...' (the first is the baseline)")
    parser.add_argument("--recipes-file", help="YAML mapping of recipe name -> list of overrides")
    parser.add_argument("--experiment", default="demo/pixel_to_point", help="geoloc-train experiment of every recipe")
    parser.add_argument("--dataset-dir", help="a prepared dataset folder (default: the default synthetic city)")
    parser.add_argument("--common", nargs="*", default=[], help="overrides given to every recipe")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (cores) per recipe")
    parser.add_argument("--pin", choices=("auto", "always", "never"), default="auto",
                        help="pin each recipe to its own cores (auto: when there are enough)")
    parser.add_argument("--route-step", type=int, default=10, help="route accuracy reported at this step")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--precision", default="auto",
                        help="trainer.precision of every recipe; auto (default): make demo's choice (bf16-mixed "
                             "where the processor has bf16 matrix instructions, else 32-true)")
    parser.add_argument("--out", help="output folder (default outputs/fixed_budget/<date-time>)")
    parser.add_argument("--poll-s", type=float, default=2.0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    try:
        report = run(args)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0 if all(r["returncode"] == 0 for r in report["results"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
