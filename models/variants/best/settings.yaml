# The cost of models/variants/best (docs/reproduction.md, section 7): each paper scenario's
# squared relative excess of J over its shortest collision-free path (sim/shortest_path.py,
# the values `fuzzydsl run` prints), so the worst ratio weighs most, plus 0.01 per mm the
# closest approach comes within 8 mm of an obstacle (a 3 mm intrusion outweighs a path 5%
# longer than the shortest); collisions rank below everything.
objective:
  match:
    weight: 1
    values: {ix-1: 363.49, ix-2: 436.10, ix-3: 327.74, x-1: 437.63, x-2: 433.31,
             x-3: 398.45, x-4: 437.63}
  clearance: {weight: 0.01, margin: 8}
  failures: collisions_last
