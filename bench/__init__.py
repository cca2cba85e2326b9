"""Benchmarks: accuracy and speed against the paper and named peers, measured in one run."""
