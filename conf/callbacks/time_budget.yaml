# With trainer.max_time set: the epoch count and the cosine schedule fitted to the time left after the first
# epoch (geoloc/training/time_budget.py), so a slow machine trains fewer epochs with a complete schedule
# instead of being cut mid-schedule. On in the demo's experiments (conf/experiment/demo/); elsewhere:
#   geoloc-train 'callbacks=[default,time_budget]' ++trainer.max_time=00:00:15:00
time_budget:
  _target_: geoloc.training.time_budget.TimeBudgetSchedule
  margin: 1.0
