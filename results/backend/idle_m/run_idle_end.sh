#!/bin/bash
# idle end-of-session rounds: back-end bench new/base/new, then fast no-heading seeds 1-3 new/base alternating
o=/tmp/lead5/idle_end; NEW=/work/main; BASE=/tmp/h2/base5
bench() { # code tag
  uptime > $o/bench_$2.load
  (cd $1 && PYTHONPATH=$1 /usr/bin/time -v nice -n -10 python -m aeromap_fg.benchmarks.backend --cache /work/main/runs/backend_bench --compare-dir /tmp/h1/base --out $o/bench_$2.json) > $o/bench_$2.log 2>&1
  uptime >> $o/bench_$2.load
}
fast() { # code tag seed
  f=$o/fast_$2_s$3_nohead; uptime > $f.load
  (cd $1 && PYTHONPATH=$1 /usr/bin/time -v python -m aeromap_fg.benchmarks.single_frame flights --flight /tmp/lowalt_s$3/flights/lowalt_flight --methods ours --threads 1 --prior-cov --every 2 --config fast --set no_heading=true --out $f.json) > $f.log 2>&1
  uptime >> $f.load
}
bench $NEW new1; bench $BASE base1; bench $NEW new2
for S in 1 2 3; do fast $NEW new $S; fast $BASE base $S; done
touch $o/done
