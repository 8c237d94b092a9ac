#!/bin/bash
# second idle round of the back-end bench: new, base, new, base, new
o=/tmp/lead5/idle_end2; NEW=/work/main; BASE=/tmp/h2/base5
bench() { uptime > $o/bench_$2.load
  (cd $1 && PYTHONPATH=$1 /usr/bin/time -v nice -n -10 python -m aeromap_fg.benchmarks.backend --cache /work/main/runs/backend_bench --compare-dir /tmp/h1/base --out $o/bench_$2.json) > $o/bench_$2.log 2>&1
  uptime >> $o/bench_$2.load; }
bench $NEW new3; bench $BASE base2; bench $NEW new4; bench $BASE base3; bench $NEW new5
touch $o/done
