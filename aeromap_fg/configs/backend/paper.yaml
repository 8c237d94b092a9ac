# The paper's set-up: chi2(6, 0.95) gate, no robust kernel, PnP covariance as given.
gate:
  chi2: 12.59
# Lost: horizontal sigma above 30 m, or refusals for 5 s since the last accepted fix;
# re-anchored on 3 fixes over at least 2 s that agree through the odometry.
reacquire:
  enabled: true
  lost_sigma_m: 30.0
  lost_after_s: 5.0
  min_fixes: 3
  min_span_s: 2.0
  window_s: 30.0
  agree_chi2: 12.59
  agree_odometry_scale: 4.0
  agree_max_sigma_m: 15.0
robust:
  kernel: none
measurement:
  cov_scale: 1.0
  floor_rot_deg: 0.0
  floor_pos_m: 0.0
fixed_lag:
  lag_s: 5.0
  smoothed_cov_record_s: 0.0  # every leaving key's marginal, as before December 2026: a few-minute flight's smoothed NEES needs its samples (the default, 10 s, is for long replays)
keyframe_interval_s: 1.0
