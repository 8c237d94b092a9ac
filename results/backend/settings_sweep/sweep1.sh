cd "$(dirname "$0")"  # with OUT=/tmp/h1/prof BASE=/tmp/h1/base in the environment
for w in 10 20 30 45; do nice python3 exp.py isam2 "w$w" "{\"isam2\": {\"causal_window_s\": $w}}"; done
for th in 0.03 0.1; do nice python3 exp.py isam2 "th$th" "{\"isam2\": {\"relinearize_threshold\": $th}}"; done
nice python3 exp.py isam2 skip10 '{"isam2": {"relinearize_skip": 10}}'
nice python3 exp.py isam2 norelin '{}' '{"enableRelinearization": false}'
nice python3 exp.py isam2 cachelin '{}' '{"cacheLinearizedFactors": false}'
nice python3 exp.py isam2 qr '{}' '{"factorization": "QR"}'
