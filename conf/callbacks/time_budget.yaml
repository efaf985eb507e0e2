# With trainer.max_time set: the schedule fitted to the time limit (geoloc/training/time_budget.py), so a slow
# machine ends on a complete schedule instead of being cut mid-schedule. On in the demo's experiments
# (conf/experiment/demo/); elsewhere:
#   geoloc-train 'callbacks=[default,time_budget]' ++trainer.max_time=00:00:15:00
time_budget:
  _target_: geoloc.training.time_budget.TimeBudgetSchedule
  # step: before every step, one cosine over the steps that fit, measured as it trains, ending mid-epoch if
  # need be (validated and checkpointed there); epoch: after epoch 0, the epochs that fit and a cosine over
  # them (an epoch that would not fit is not started). step is ahead in the fixed-budget comparison of
  # docs/performance.md ("The time budget per step": 1.75 epochs against 1 in 12 minutes, route@10 2.3x)
  schedule: step
  # scales the time left before dividing by the measured pace (1: all of it)
  margin: 1.0
  # step schedule: share of the limit kept for the final validation until an epoch boundary was measured
  reserve: 0.05
