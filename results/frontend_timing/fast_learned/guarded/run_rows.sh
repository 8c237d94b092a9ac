#!/bin/bash
# usage: run.sh CODE_DIR OUT_DIR PRESET "SEEDS": seeds x 3 conditions (heading, nohead, s50), sequentially, every 2nd frame
code=$1; out=$2; preset=$3; seeds=$4; shift 4
mkdir -p $out
for S in $seeds; do
for cond in heading nohead s50; do
  case $cond in heading) extra="";; nohead) extra="--set no_heading=true";; s50) extra="--prior-sigma 50";; esac
  case $S in 8|9|10|11) fl=/tmp/h2/lowalt_s$S;; *) fl=/tmp/lowalt_s$S;; esac
  f=$out/${preset}_s${S}_${cond}
  [ -s $f.json ] && continue
  uptime > $f.load
  (cd $code && PYTHONPATH=$code nice -n 10 /usr/bin/time -v python -m aeromap_fg.benchmarks.single_frame flights \
     --flight $fl/flights/lowalt_flight --methods ours --threads 1 --prior-cov --every 2 --config $preset $extra "$@" \
     --out $f.json) > $f.log 2>&1
  uptime >> $f.load
done; done
