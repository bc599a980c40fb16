"""Benchmarks: run as modules (``python -m benchmarks.<name>``); figures are medians with a baseline from the same
run."""
