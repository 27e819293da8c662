"""Metrics, ground-truth comparisons and benchmarks (one module per ``arlight bench NAME``)."""
