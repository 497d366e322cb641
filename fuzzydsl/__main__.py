"""`python -m fuzzydsl`: the same command line as the `fuzzydsl` script."""

from .cli.main import entry

entry()
