# old = git archive 2002e9a | tar -x -C /tmp/h1/src_2002e9a (the code this session started from)
# interleaved old/new fuse CPU on the 10-min bench inputs (load changes hit both alike)
for i in 1 2 3 4; do for name in ekf fixed-lag isam2; do for src in /tmp/h1/src_2002e9a "$(dirname "$0")"/../../..; do
  nice -n -10 python3 "$(dirname "$0")"/interleaved_one.py $src $name 10
done; done; done
