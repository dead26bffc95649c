#!/bin/bash
# A/B: session 29's code (worktree) and this session's, back to back, same data
set -e
for round in 1 2; do
  for side in old new; do
    if [ $side = old ]; then dir=/tmp/s30/wt-old; else dir=/work/main; fi
    rm -rf /tmp/s30/ab-$side-$round
    ( cd $dir && /usr/bin/time -f "$side round $round: wall %e s, user %U, max RSS %M KiB" env PYTHONPATH=$dir python -m nbv.run --preset tuned-3d --objects 1 --inits 2 --out /tmp/s30/ab-$side-$round 2>&1 | grep -E "episodes in|seconds per decision|wall" )
  done
done
