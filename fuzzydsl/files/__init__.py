"""Reading and writing files: atomic writes, checked outputs, bounded YAML input."""
