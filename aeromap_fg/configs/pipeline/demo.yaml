# aeromap-fg demo: the embedded synthetic site, localized once, fused by every estimator.
sim: default                 # simulation preset (configs/sim/) or YAML path
seed: 0                      # world seed
frontend: default            # front-end preset (configs/frontend/) or YAML path
frontend_overrides:          # SIFT: needs no torch and keeps the demo within minutes on a CPU
  matcher: sift              # (ALIKED + LightGlue registers more pairs but costs far more CPU per pair: results/registration/README.md)
prior_sigma_m: 20.0          # coarse prior for the offline front end: gt + N(0, sigma^2) per axis
heading_sigma_deg: 5.0
prior_seed: 0
every: 1                     # localize every N-th map-update frame
latency: 0.5                 # seconds from capture to arrival (reproducible); or measured (the front end's wall time)
odometry:
  source: ref-odom           # the paper's stochastic odometry from the reference trajectory
  seed: 0
  rate: null                 # Hz; null = the reference's own rate (30 Hz)
backend: paper               # backend preset (configs/backend/) shared by every estimator
estimators:                  # label -> estimator name + overrides of the backend preset
  ekf: {estimator: ekf}
  fixed-lag-5s: {estimator: fixed-lag, backend: {fixed_lag: {lag_s: 5.0}}}
  isam2: {estimator: isam2}
evaluation:
  lengths: [100, 200, 500, 1000, 1500, 2000]
  success_m: 50.0
