"""Checked IR to compiled objects: controller plans, system graphs, batched evaluators.

Named `compiler`, not `compile`, so that it never shadows the public `fuzzydsl.compile`."""
