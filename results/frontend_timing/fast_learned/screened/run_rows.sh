#!/bin/bash
# usage: run_rows.sh CODE_DIR OUT_DIR PRESET "SEEDS" [--set ...]: seeds x 3 conditions, sequentially
code=$1; out=$2; preset=$3; seeds=$4; shift 4
mkdir -p $out
for S in $seeds; do
for cond in heading nohead s50; do
  case $cond in heading) extra="";; nohead) extra="--set no_heading=true";; s50) extra="--prior-sigma 50";; esac
  f=$out/${preset}_s${S}_${cond}
  [ -s $f.json ] && continue
  uptime > $f.load
  (cd $code && PYTHONPATH=$code nice -n 10 /usr/bin/time -v python -m aeromap_fg.benchmarks.single_frame flights \
     --flight /tmp/lowalt_s$S/flights/lowalt_flight --methods ours --threads 1 --prior-cov --every 2 --config $preset $extra "$@" \
     --out $f.json) > $f.log 2>&1
  uptime >> $f.load
done; done
