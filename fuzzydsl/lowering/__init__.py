"""Tree to IR, one module per declaration kind; `fuzzydsl.lower` is the entry point."""
