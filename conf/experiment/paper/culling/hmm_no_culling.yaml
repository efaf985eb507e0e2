# @package _global_
# Figure localization (a) beside the paper's search (beyond the paper, issue 19), curves "HMM, no culling": the
# HMM forward filter over every window (evaluation only).
evaluation:
  route:
    method: hmm
    hmm:
      culling: null

paper_row: HMM, no culling
