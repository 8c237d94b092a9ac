# aeromap-fg sweep: (flight x estimator x seed x configuration) fusion jobs on shared measurements.
world: tiny                 # simulate this preset (cached) ... or list flight directories under `flights:`
world_seed: 0
# flights: [path/to/flights/a, path/to/flights/b]
# measurements: {a: path/to/a/measurements.csv}   # flight name -> CSV the front end already wrote: not re-localized
frontend: default           # front end run once per flight (cached), shared by every fusion job
frontend_overrides: {matcher: sift}
prior_sigma_m: 20.0
every: 1
seeds: [0, 1]               # ref-odom noise seeds
odometry_noise_model: density   # ref-odom's constant terms per sqrt(s); per_step: the published figures
configs:                    # backend configurations: label -> preset name (configs/backend/) + overrides
  paper: {preset: paper}
  huber: {preset: paper, overrides: {robust: {kernel: huber, refused_to_smoother: true}}}
estimators:                 # label -> estimator name + overrides
  ekf: {estimator: ekf}
  fixed-lag-5s: {estimator: fixed-lag, overrides: {fixed_lag: {lag_s: 5.0}}}
  isam2: {estimator: isam2}
evaluation: {lengths: [100, 200, 500, 1000, 1500, 2000], success_m: 50.0}   # plots: false -> tables and metrics only
