"""Benchmarks that call the package's own code (run as ``python -m aeromap_fg.benchmarks.NAME``)."""
