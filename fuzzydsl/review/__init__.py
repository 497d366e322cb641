"""What a reviewer reads: canonical text, semantic diffs, explanations, plots and graphs."""
