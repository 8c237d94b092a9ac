cd "$(dirname "$0")"  # with OUT=/tmp/h1/prof BASE=/tmp/h1/base in the environment
nice python3 exp.py isam2 s4_thmap '{}' '{"thmap": [0.01, 0.1]}'
nice python3 exp.py isam2 s4_w30thmap '{"isam2": {"causal_window_s": 30}}' '{"thmap": [0.01, 0.1]}'
nice python3 exp.py isam2 s4_thmap_r02 '{}' '{"thmap": [0.02, 0.1]}'
