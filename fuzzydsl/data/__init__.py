"""Data files: CSV tables of a model's inputs and outputs, and models as column functions."""
