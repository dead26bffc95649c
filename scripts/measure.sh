#!/usr/bin/env bash
# Post-training measurements recorded in docs/RESULTS.md (logs in results/logs/).
set -uo pipefail
cd "$(dirname "$0")/.."
mkdir -p results/logs
python3 -m render.bench --objects 4 > results/logs/render_bench.txt 2>&1
python3 -m model.bench > results/logs/model_bench.txt 2>&1
python3 -m nbv.bench --decisions 3 > results/logs/nbv_bench.txt 2>&1
OMP_NUM_THREADS=1 python3 -m eval.recon --data data/abc --checkpoint checkpoints/cpu3d.pt --split test \
  --out results/recon --mc-resolution 32 > results/logs/recon.txt 2>&1 &
OMP_NUM_THREADS=1 python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu3d.pt --split test \
  --policies candidate,gradient,random,even,odd,oracle --objects 6 --inits 2 --budget 5 \
  --iou-points 20000 --oracle-points 5000 --out results/nbv-6x2 > results/logs/nbv_run.txt 2>&1 &
wait
