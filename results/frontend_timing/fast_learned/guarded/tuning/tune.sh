#!/bin/bash
# tune.sh CODE TAG COND [--set ...]: the tuning split (s0 every 2nd, s1212 first 13, s4-s7), one condition, with diag
code=$1; tag=$2; cond=$3; shift 3
case $cond in heading) extra="";; nohead) extra="--set no_heading=true";; s50) extra="--prior-sigma 50";; esac
for W in /tmp/lowalt_s0 /tmp/lowalt_s1212 /tmp/h3/lowalt_s4 /tmp/h3/lowalt_s5 /tmp/lead/fresh/lowalt_s6 /tmp/lead/fresh/lowalt_s7; do
  lim=""; [ $W = /tmp/lowalt_s1212 ] && lim="--limit 13"
  f=${TUNE_OUT:-/tmp/h2/s5/tune}/${tag}_${cond}_$(basename $W)
  [ -s $f.json ] && continue
  uptime > $f.load
  (cd $code && PYTHONPATH=$code nice -n 5 /usr/bin/time -v python /work/main/results/frontend_timing/fast_learned/guarded/tuning/diag.py $f.json \
     --flight $W/flights/lowalt_flight --methods ours --threads 1 --prior-cov --every 2 --config fast $lim $extra "$@") > $f.log 2>&1
  uptime >> $f.load
done
