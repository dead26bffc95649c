#!/usr/bin/env bash
# The main job on the built-in default: build the default dataset (if missing or incomplete; a
# re-run resumes), a short next-best-view benchmark with the shipped checkpoint, the analysis of
# whether its uncertainty predicts error, and one HTML report (its path is printed last). A
# results/nbv-short of an older version's settings is renamed to results/nbv-short.old first.
# The full default benchmark is `python -m nbv.run` with no flags (docs/results.md gives its cost).
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m render.build_abc --out data/abc
python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu3d.pt --split test \
  --policies candidate,candidate+scorer,gradient,random,even,odd,oracle --objects 4 --inits 2 --budget 5 \
  --iou-points 20000 --oracle-points 5000 --out results/nbv-short --move-other-run
python3 -m eval.analyse results/nbv-short --episodes 2 --gradient-episodes 1 \
  --calibration-objects 5 --calibration-points 5000
python3 -m eval.report results/nbv-short
