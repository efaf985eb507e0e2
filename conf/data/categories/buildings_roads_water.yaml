# The paper's semantic ablation: buildings, residential roads and water (ids 4, 13, 19).
keep: [4, 13, 19]
