# The paper's semantic ablation: buildings and residential roads (ids 4, 13).
keep: [4, 13]
