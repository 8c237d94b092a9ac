# old = git archive 27acc72 | tar -x -C /tmp/h1w/src0 (the code this session started from)
# old and new alternately on the 134-min bench inputs, three rounds (load changes hit both alike)
here="$(cd "$(dirname "$0")" && pwd)"
for i in 1 2 3; do for name in fixed-lag isam2 ekf; do for src in /tmp/h1w/src0 "$here"/../../..; do
  nice -n -10 python3 "$here"/one.py "$src" $name
done; done; done
