"""The language: text to checked IR (grammar, parser, lowering, loader, IR, checks, slots),
and its vocabulary (shapes, operators, norms, NaN policies, diagnostics)."""
