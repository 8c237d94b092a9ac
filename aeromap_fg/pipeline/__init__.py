"""End-to-end pipelines: the demo, the online localization loop, run directories and sweeps."""
