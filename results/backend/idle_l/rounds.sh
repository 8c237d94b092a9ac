#!/bin/bash
# interleaved idle rounds: this session's code (new) and 27acc72 (base), same inputs
cd /work/main
for r in 1 2 3; do
  uptime >> /tmp/lead/idle/rounds_load.txt
  nice -n -10 python -m aeromap_fg.benchmarks.backend --compare-dir /tmp/h1/base --out /tmp/lead/idle/new_r$r.json > /tmp/lead/idle/new_r$r.txt 2>&1
  (cd /tmp/lead/base27 && PYTHONPATH=. nice -n -10 python -m aeromap_fg.benchmarks.backend --cache /work/main/runs/backend_bench --compare-dir /tmp/h1/base --out /tmp/lead/idle/base_r$r.json > /tmp/lead/idle/base_r$r.txt 2>&1)
done
uptime >> /tmp/lead/idle/rounds_load.txt
echo done > /tmp/lead/idle/rounds_done
