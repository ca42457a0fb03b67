"""Trials of the paper's methods in the cell: seeded placements, one JSON line per trial."""
