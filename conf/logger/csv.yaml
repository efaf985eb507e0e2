# CSV files under the run folder (the default dashboard: readable with any tool, no service).
csv:
  _target_: geoloc.training.csv_logger.CSVLogger   # Lightning's, appending across processes
  save_dir: ${paths.output_dir}
  name: csv
  version: ""
  prefix: ""
