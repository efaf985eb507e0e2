# Recipes for benchmarks/fixed_budget.py at the demo scale: today's demo recipe first (the baseline), then each
# lever of issue 17 alone, then all of them. On a 2-core machine run two at a time (one core each), e.g.
#   .venv/bin/python benchmarks/fixed_budget.py --budget-min 12 --experiment demo/pixel_to_point \
#     --recipe "today:" --recipe "smooth: loss.label_smoothing=0.1"
# A recipe that sets `callbacks=[...]` lists time_budget too, as the demo's experiments do (the schedule fitted
# to the budget is part of today's recipe). Or the whole file on a machine with a core per recipe:
#   .venv/bin/python benchmarks/fixed_budget.py --budget-min 12 --recipes-file benchmarks/recipes/demo_levers.yaml
today: []
label_smoothing:
  - loss.label_smoothing=0.1
learnable_temperature:
  - loss.learnable_temperature=true
ema:
  - callbacks=[default,ema,time_budget]
  - callbacks.ema.decay=0.998
gps_batches:
  - callbacks=[default,gps_batches,time_budget]
gps_batches_masked:
  - callbacks=[default,gps_batches,time_budget]
  - loss.neighbour_radius_m=15
shared_point_sample:
  - data.augmentation.points.shared_sample=true
warmup_higher_lr:
  - scheduler.warmup.epochs=1
  - optimizer.lr=3e-3
all:
  - loss.label_smoothing=0.1
  - loss.learnable_temperature=true
  - callbacks=[default,ema,gps_batches,time_budget]
  - callbacks.ema.decay=0.998
  - loss.neighbour_radius_m=15
  - scheduler.warmup.epochs=1
  - optimizer.lr=3e-3
  - data.augmentation.points.shared_sample=true
