"""Analyses of the design and of the closed loop, as plain data (JSON-ready dicts)."""
