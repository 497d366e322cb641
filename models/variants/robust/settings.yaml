# Settings of the robust tune (docs/reproduction.md, "Safe on layouts it never saw"): the
# path length, plus 50 per mm the closest approach comes within 25 mm of an obstacle
# (safety bought at a price no path length can pay back within the margin), and a collision
# ranked below every individual without one, whatever its misses.
objective:
  J: 1
  clearance: {weight: 50, margin: 25}
  failures: collisions_last
