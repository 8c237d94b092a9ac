# Every odometry step a key and the smallest window: fixed-lag reproduces the EKF.
keyframe_interval_s: 0.0
fixed_lag:
  lag_s: 0.0
