#!/bin/bash
# A/B: the session's start (a worktree of e83cbe6 at /tmp/s31/wt-old: git worktree add /tmp/s31/wt-old e83cbe6) and the band
# grid (16^3 and = grid), back to back, same data; as run in session 31
set -e
for round in 1 2; do
  for side in old same 16; do
    if [ $side = old ]; then dir=/tmp/s31/wt-old; extra=""; else dir=/work/main; fi
    [ $side = 16 ] && extra="--band-grid 16"
    [ $side = same ] && extra=""
    [ $side = same ] && [ $round = 2 ] && continue
    rm -rf /tmp/s31/ab-$side-$round
    ( cd $dir && /usr/bin/time -f "$side round $round: wall %e s, user %U, max RSS %M KiB" env PYTHONPATH=$dir python -m nbv.run --preset tuned-3d --objects 1 --inits 2 --data /work/main/data/abc --out /tmp/s31/ab-$side-$round $extra 2>&1 | grep -E "episodes in|seconds per decision|wall" )
  done
done
