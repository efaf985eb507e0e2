# Every semantic category of the crop (24-D one-hot).
keep: null
