cd "$(dirname "$0")"  # with OUT=/tmp/h1/prof BASE=/tmp/h1/base in the environment
nice python3 exp.py isam2 w30th0.1 '{"isam2": {"causal_window_s": 30, "relinearize_threshold": 0.1}}'
nice python3 exp.py isam2 w10th0.1 '{"isam2": {"causal_window_s": 10, "relinearize_threshold": 0.1}}'
nice python3 exp.py isam2 ref2 '{}'
nice python3 exp.py fixed-lag fl_th0.1 '{"fixed_lag": {"relinearize_threshold": 0.1}}'
nice python3 exp.py fixed-lag fl_ref2 '{}'
nice python3 exp.py fixed-lag fl_batch '{"fixed_lag": {"method": "batch"}}'
