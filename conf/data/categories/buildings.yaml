# The paper's semantic ablation: buildings only (id 4).
keep: [4]
