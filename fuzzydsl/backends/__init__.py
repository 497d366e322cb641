"""Plans to numbers: the NumPy interpreter (the reference), emitted Python, numba."""
