#!/usr/bin/env bash
# The paper's third setting, short: CO3D-like recorded sequences generated with Mitsuba (CO3D itself
# cannot be downloaded here), the next-best-view protocol on their frames (10 frames of each held
# out, PSNR after each acquired view) with the shipped 2D model for sequences, and one HTML report
# (its path is printed last). A re-run resumes. For CO3D itself: nbv.run --sequences CO3D_ROOT/CATEGORY.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m render.build_sequences --out data/sequences-short --sequences 3 --frames 100 --families all \
  --mask-noise 1.0 --seed 1
python3 -m nbv.run --sequences data/sequences-short --checkpoint checkpoints/cpu2d-sequences.pt --split all \
  --inits 1 --budget 5 --psnr-pixels 100 --out results/sequences-short --move-other-run
python3 -m eval.report results/sequences-short
