#!/bin/bash
# usage: run.sh CODE TAG "WORLDS" "CONDS" [--set ...]; WORLDS: s0 s1212 s4 s5 s6 s7
code=$1; tag=$2; worlds=$3; conds=$4; shift 4
out=/tmp/h2/tune/$tag; mkdir -p $out
for w in $worlds; do for c in $conds; do
  case $w in s0) fl=/tmp/lowalt_s0; lim="";; s1212) fl=/tmp/lowalt_s1212; lim="--limit 13";; s4|s5) fl=/tmp/h3/lowalt_$w; lim="";; s6|s7) fl=/tmp/lead/fresh/lowalt_$w; lim="";; esac
  case $c in heading) ex="";; nohead) ex="--set no_heading=true";; s50) ex="--prior-sigma 50";; esac
  f=$out/${w}_$c; [ -s $f.json ] && continue
  uptime > $f.load
  (cd $code && PYTHONPATH=$code nice -n 10 /usr/bin/time -v python -m aeromap_fg.benchmarks.single_frame flights --flight $fl/flights/lowalt_flight \
     --methods ours --threads 1 --prior-cov --every 2 $lim --config fast $ex "$@" --out $f.json) > $f.log 2>&1
  uptime >> $f.load
done; done
