# geoloc-report: a sweep's output folder -> the paper's table (Markdown, CSV) and figures (PNG).
#   geoloc-report outputs/train/multirun/fusion          (the same as sweep_dir=outputs/train/multirun/fusion)
#   geoloc-report --all outputs --out docs/results       (every sweep -> docs/results.md, the results page)
# Writes report.md, a CSV per table and the figures into <sweep_dir>/report/ (or report_dir); the paper's
# own numbers stand beside ours (geoloc/report/paper_numbers.py), failed or missing jobs are listed.
defaults:
  - paths: default
  - hydra: default
  - _self_

task_name: report
# The multirun folder of a sweep (outputs/<task>/multirun/<sweep>/); required.
sweep_dir: null
# Where the report goes; null: <sweep_dir>/report.
report_dir: null
# Also print the report to the console.
print: true
# The results page (geoloc-report --all <root> --out <folder>): every sweep folder under all_dir (e.g. outputs)
# into <results_dir>.md, its figures into <results_dir>/; null: a single sweep's report (sweep_dir).
all_dir: null
results_dir: docs/results

hydra:
  # --help starts with what the app does and an example (the rest: conf/hydra/default.yaml)
  help:
    header: |-
      geoloc-report: a sweep's output folder -> the paper's table (Markdown, CSV) and figures (PNG) with the
      paper's numbers beside ours; the folder of an hparams_search lists its Optuna trials.
      Example: geoloc-report outputs/train/multirun/fusion; all sweeps into one page:
      geoloc-report --all outputs --out docs/results
  # the report folder is also the run folder (its log and .hydra/ beside report.md)
  run:
    dir: ${geoloc_report_dir:${sweep_dir},${report_dir},${paths.output_root}}
