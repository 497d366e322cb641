"""A one-input Sugeno controller whose fitted cells a test can work out by hand.

Three Gaussians (eq. 5) on [0, 10], the middle one's width a tunable slot, and a tunable
three-cell table: the outputs are the normalised memberships times the cells.
"""

from __future__ import annotations

import numpy as np

MODEL = """
input x [0, 10] {
  LO = gauss(0, 2.5)
  MID = gauss(5, 2.5 tunable [1, 4])
  HI = gauss(10, 2.5)
}
output y [0, 100]
table Y(x) tunable [0, 100] {
  x \\ y | LO  MID  HI
  y     | 10   50   30
}
controller c(x) -> (y) {
  default 0
  y = table Y
}
"""


def memberships(x: np.ndarray, sigma_mid: float = 2.5) -> np.ndarray:
    """Normalised firing strengths, written out from eq. (5): exp(-((x - a) / s)^2)."""
    w = np.stack([np.exp(-((x - c) / s) ** 2)
                  for c, s in ((0, 2.5), (5, sigma_mid), (10, 2.5))], axis=1)
    return w / w.sum(axis=1, keepdims=True)
