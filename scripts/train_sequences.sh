#!/usr/bin/env bash
# The shipped 2D model for recorded sequences (checkpoints/cpu2d-sequences.pt), from scratch:
# 240 CO3D-like sequences of all 24 part families (imperfect masks, 1 px of boundary noise; 25 min
# on two cores), then the shipped ABC 2D model checkpoints/cpu2d.pt trained further on the frames of
# the 192 training sequences, chosen on the validation sequences' PSNR (about 1 CPU hour at one
# thread with another job beside). A re-run resumes both steps.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-runs/cpu2d-sequences}
python -m render.build_sequences --out data/sequences --sequences 240 --frames 100 --families all --mask-noise 1.0
resume=(); [ -f "$OUT/train.json" ] && resume=(--resume)
python -m model.train --sequences data/sequences --supervision 2d --profile cpu --out "$OUT" --init checkpoints/cpu2d.pt \
  --lr 2.5e-4 --steps 3000 --lr-decay 500:3000 --val-every 250 --patience 8 --max-minutes 75 --threads 1 --no-progress "${resume[@]}"
echo "best checkpoint (chosen on validation): $OUT/best.pt"
