#!/usr/bin/env bash
# The 3D model on the wider shape families, trained in chained, resumable runs.
#
#   bash scripts/train_diverse.sh            # builds data/diverse if needed, then trains or resumes
#   HOURS=2 THREADS=2 bash scripts/train_diverse.sh
#
# Data: 480 procedural parts of all 24 families (python -m render.build_abc --families all); five
# families are held out of train and val (the "holdout" split), the measure of shapes never trained
# on. 1500 more parts of the 19 other families (seed 5, data/diverse-extra) join the training
# objects: the shipped model saw about 3000 parts, and 305 alone did not move its curve. Training
# starts from the shipped checkpoints/cpu3d.pt and runs in chunks of CHUNK_MIN minutes,
# each resuming the last (runs/cpu3d-diverse/last.pt: weights, optimiser, data order, curve), so a
# stopped machine loses at most one validation interval; run the script again to go on. Stops
# after HOURS hours, or for good when validation has not improved for 20 validations. The
# checkpoint is chosen on validation only (best.pt). Measured: about 3,000 steps an hour at one
# thread on an EPYC core with another job on the other core (the 40,000 steps: about 13 CPU hours).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-data/diverse}
EXTRA=${EXTRA:-data/diverse-extra}
OUT=${OUT:-runs/cpu3d-diverse}
THREADS=${THREADS:-1}
HOURS=${HOURS:-8}
CHUNK_MIN=${CHUNK_MIN:-60}
HOLDOUT=bent_tube,bolt_and_washer,deep_cup,heat_sink,shelled_enclosure

python -m render.build_abc --out "$DATA" --objects 480 --families all --holdout-families "$HOLDOUT"
TRAINED=$(python -c "from render.shapes import FAMILY_SETS; h='$HOLDOUT'.split(','); print(','.join(f for f in FAMILY_SETS['all'] if f not in h))")
python -m render.build_abc --out "$EXTRA" --objects 1500 --seed 5 --families "$TRAINED" --workers 2
mkdir -p "$(dirname "$OUT")"
deadline=$(( $(date +%s) + HOURS * 3600 ))
while [ "$(date +%s)" -lt "$deadline" ]; do
  resume=(); [ -f "$OUT/train.json" ] && resume=(--resume)
  python -m model.train --data "$DATA" --extra-data "$EXTRA" --supervision 3d --profile cpu --out "$OUT" --init checkpoints/cpu3d.pt \
    --lr 5e-4 --steps 40000 --lr-decay 8000:40000 --val-every 500 --patience 20 --max-minutes "$CHUNK_MIN" \
    --threads "$THREADS" --no-progress "${resume[@]}" | tee -a "$OUT.log"
  tail -n 1 "$OUT.log" | grep -q "time limit" || break    # max steps or early stopping: done
done
echo "best checkpoint (chosen on validation): $OUT/best.pt; held-out families: python -m eval.recon --data $DATA --split holdout --checkpoint $OUT/best.pt --out results/recon-holdout"
