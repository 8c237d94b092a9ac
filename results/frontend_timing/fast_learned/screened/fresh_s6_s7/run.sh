#!/bin/bash
# fresh lowalt seeds 6 and 7 (never simulated before this run), the shipped fast preset at 69e0883
set -e
cd /tmp/lead/wt_head
export PYTHONPATH=/tmp/lead/wt_head
for s in 6 7; do nice python -m aeromap_fg simulate --config lowalt --seed $s --out /tmp/lead/fresh/lowalt_s$s --no-progress > /tmp/lead/fresh/sim_$s.log 2>&1 & done; wait
uptime > /tmp/lead/fresh/load_start.txt
for s in 6 7; do
  F=/tmp/lead/fresh/lowalt_s$s/flights/lowalt_flight
  B="python -m aeromap_fg.benchmarks.single_frame flights --config fast --flight $F --methods ours --threads 1 --prior-cov --every 2"
  (/usr/bin/time -f "%e wall %U user" $B --out /tmp/lead/fresh/s${s}_heading.json > /tmp/lead/fresh/s${s}_heading.log 2>&1) &
  (/usr/bin/time -f "%e wall %U user" $B --set no_heading=true --out /tmp/lead/fresh/s${s}_noheading.json > /tmp/lead/fresh/s${s}_noheading.log 2>&1) &
  wait
  (/usr/bin/time -f "%e wall %U user" $B --prior-sigma 50 --out /tmp/lead/fresh/s${s}_sigma50.json > /tmp/lead/fresh/s${s}_sigma50.log 2>&1)
done
uptime > /tmp/lead/fresh/load_end.txt
touch /tmp/lead/fresh/done
