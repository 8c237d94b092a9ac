# The paper's set-up: chi2(6, 0.95) gate, no robust kernel, PnP covariance as given.
gate:
  chi2: 12.59
  lockout_after: 5
  lockout_inflate: 10.0
robust:
  kernel: none
measurement:
  cov_scale: 1.0
  floor_rot_deg: 0.0
  floor_pos_m: 0.0
fixed_lag:
  lag_s: 5.0
keyframe_interval_s: 1.0
