"""The stages of an experiment, one module each, with one pure entry point every caller uses.

``simulate.main`` (a preset -> sites and flights), ``localize.main`` (a flight against its
site -> measurements CSV), ``odometry.main`` (a source -> TUM + covariance sidecar),
``fuse.main`` (measurements + odometry through one estimator -> run directory).  The site
build (``aeromap_fg.site.build.build_site``) and the evaluation
(``aeromap_fg.evaluation``) are stages of their own packages.  The CLI, the demo, the
online loop, the paper tables, sweeps and benchmarks all call these; none re-implements
them.  Files between stages: ``docs/formats.md``.
"""
