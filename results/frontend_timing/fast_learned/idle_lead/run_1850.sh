#!/bin/bash
# idle-machine timing of the shipped fast preset without a heading, held-out seeds 1-3 (code 790b70f)
out=/tmp/lead5/idle_fast
for S in 1 2 3; do
  f=$out/fast_s${S}_nohead
  uptime > $f.load
  /usr/bin/time -v python -m aeromap_fg.benchmarks.single_frame flights --flight /tmp/lowalt_s$S/flights/lowalt_flight --methods ours --threads 1 --prior-cov --every 2 --config fast --set no_heading=true --out $f.json > $f.log 2>&1
  uptime >> $f.load
done
touch $out/done
