# Same gate; smoothers also keep gate-refused measurements under a Cauchy kernel, so
# that in hindsight they can use a good measurement the causal gate refused.
gate:
  chi2: 12.59
# re-acquisition as in paper.yaml
reacquire:
  lost_sigma_m: 30.0
  lost_after_s: 5.0
  min_fixes: 3
  min_span_s: 2.0
robust:
  kernel: cauchy
  k: 2.5
  refused_to_smoother: true
measurement:
  floor_pos_m: 0.5
  floor_rot_deg: 0.2
fixed_lag:
  lag_s: 10.0
  smoothed_cov_record_s: 0.0  # every leaving key's marginal, as before December 2026: a few-minute flight's smoothed NEES needs its samples (the default, 10 s, is for long replays)
keyframe_interval_s: 1.0
