# Settings of the calibration (docs/reproduction.md, "Calibration"): the cost is the squared
# relative error of each paper scenario's J to the paper's "before" value (Tables IX, X);
# collisions and misses rank below every success, as always.
objective:
  match: {weight: 1, paper: before}
