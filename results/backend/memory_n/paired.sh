#!/bin/bash
# paired bench: base (790b70f, git archive) then new (CODE dir), same cached inputs; args: CODE OUTPREFIX
CODE=$1; OUT=$2
for which in base new; do
  if [ $which = base ]; then D=/tmp/h1/s5/base_code; else D=$CODE; fi
  echo "== $which $(date +%T) $(uptime)"
  (cd $D && PYTHONPATH=$D /usr/bin/time -v nice -n 0 python -m aeromap_fg.benchmarks.backend --cache /work/main/runs/backend_bench --compare-dir /tmp/h1/base --reference none --out ${OUT}_$which.json 2>&1 | grep -E "^\| (ekf|fixed|isam2)|all estimators|User time|System time|Elapsed|Minor|Maximum res" | cut -c1-120)
done
echo "== end $(date +%T) $(uptime)"
