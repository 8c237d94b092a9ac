# aeromap-fg sweep: a back-end study (3 estimators x 10 odometry seeds) on one terra3d flight's cached
# measurements; no simulation, no front end (docs/backend_speed.md, "Sweep").  Paths are relative to the
# repository root; the flight and its measurements are the cached world of results/MANIFEST.md
# (paper_tables_online: runs/paper_online).
#   aeromap-fg sweep --spec aeromap_fg/configs/sweeps/terra3d_backend.yaml --out runs/sweep_backend --workers 2
flights: [runs/paper_online/world/flights/t3d_f01]
measurements:               # flight name -> measurements.csv already made by the front end (not re-localized)
  t3d_f01: runs/paper_online/runs_online/t3d_f01/ours-ekf/measurements.csv
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]   # ref-odom noise seeds
configs:
  paper: {preset: paper}
estimators:
  ekf: {estimator: ekf}
  fixed-lag-5s: {estimator: fixed-lag, overrides: {fixed_lag: {lag_s: 5.0}}}
  isam2: {estimator: isam2}
evaluation: {lengths: [100, 200, 500, 1000], success_m: 50.0, plots: false}   # tables only; true adds the figures
