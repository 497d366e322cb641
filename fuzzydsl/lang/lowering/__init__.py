"""Tree to IR, one module per declaration kind; `fuzzydsl.lang.lower` is the entry point."""
