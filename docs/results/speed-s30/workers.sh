#!/bin/bash
for round in 1 2; do
  for w in 1 2; do
    rm -rf /tmp/s30/w$w-$round
    /usr/bin/time -f "workers $w round $round: wall %e s, user %U s, max RSS %M KiB" python -m nbv.run --preset tuned-3d --objects 2 --inits 2 --workers $w --out /tmp/s30/w$w-$round 2>&1 | grep -E "episodes in|seconds per decision|wall"
  done
done
