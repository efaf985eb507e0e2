# @package _global_
# Figure localization (a) beside the paper's search (beyond the paper, issue 19), curves "HMM, 50 % culling": the
# HMM forward filter (evaluation.route.method=hmm, geoloc/evaluation/route_hmm.py) keeping the best half of its
# windows per step (evaluation only).
evaluation:
  route:
    method: hmm
    hmm:
      culling: 50.0

paper_row: HMM, 50 % culling
