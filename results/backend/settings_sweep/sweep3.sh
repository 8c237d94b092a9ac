cd "$(dirname "$0")"  # with OUT=/tmp/h1/prof BASE=/tmp/h1/base in the environment
for cfg in "ref|{}" "w30|{\"isam2\": {\"causal_window_s\": 30}}" "w10|{\"isam2\": {\"causal_window_s\": 10}}" "th0.1|{\"isam2\": {\"relinearize_threshold\": 0.1}}" "w30th0.1|{\"isam2\": {\"causal_window_s\": 30, \"relinearize_threshold\": 0.1}}" "w10th0.1|{\"isam2\": {\"causal_window_s\": 10, \"relinearize_threshold\": 0.1}}"; do
  nice python3 exp.py isam2 "s3_${cfg%%|*}" "${cfg#*|}"
done
nice python3 exp.py fixed-lag s3_fl_ref '{}'
nice python3 exp.py fixed-lag s3_fl_th0.1 '{"fixed_lag": {"relinearize_threshold": 0.1}}'
