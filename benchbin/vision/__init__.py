"""Depth-image utilities shared by policies and the CLI: validation, hole filling, table plane."""
