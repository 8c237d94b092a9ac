"""Trajectory-level baselines of the paper's table that are not part of the front end proper."""
