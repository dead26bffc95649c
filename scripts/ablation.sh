#!/usr/bin/env bash
# The generalisation ablation of the 3D model: each lever alone and their combination, trained with
# the same budget (steps and batch) on the same data (the broad variants: on as many parts of every
# family but the five held out, and random solids), then measured on the seen test split, the held-out families and
# meshes from outside the generator, with the visual hull of the same masks (and the carved network)
# beside each.
#
#   bash scripts/ablation.sh train      # trains or resumes every variant in turn (one thread)
#   bash scripts/ablation.sh evaluate   # measures every trained variant not measured yet
#   bash scripts/ablation.sh table      # the table of docs/results.md from the measurements
#
# Both loops resume: a variant whose train.json records how it stopped is not trained again, one
# killed part-way goes on from its last.pt (at most one validation interval lost); an evaluation
# set whose recon.json exists is not measured again. VARIANTS picks and orders them; the variant
# "shipped" (evaluate and table only) is checkpoints/cpu3d.pt measured on the same objects, "general"
# the result of `python -m model.recipe cpu3d-general` (GENERAL; the levers through the full recipe),
# "stage1" and "stage1-general" the first stage of the cpu3d and cpu3d-general recipes (`python -m
# model.recipe NAME --until 1-scratch --out RECIPES/recipe-NAME`: the same 6,000 steps with and
# without the levers).
# The 2D model's variants (2d-base, 2d-levers: the silhouette input and the random rotation) train
# with STEPS2D steps (the cpu2d recipe's first stage) and are measured with their PSNR as well, on
# SETS2D with EVAL2D's flags; "shipped-2d" is checkpoints/cpu2d.pt.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-data/abc}                    # training data and the seen test split (classic families)
BROAD=${BROAD:-data/broad}                # the broad variants' training data: --families broad, the five held out
HOLDOUT=${HOLDOUT:-data/holdout}          # the held-out families (python -m render.build_abc ... --holdout-families)
OUTSIDE=${OUTSIDE:-data/outside}          # meshes from outside the generator (docs/usage.md, "Test meshes")
OUT=${OUT:-runs/ablation}
STEPS=${STEPS:-1500}
STEPS2D=${STEPS2D:-1120}
SETS2D=${SETS2D:-holdout}                 # the sets the 2D variants are measured on (their PSNR costs)
EVAL2D=${EVAL2D:-"--objects 20 --psnr-views 5"}   # and their PSNR on how many
GENERAL=${GENERAL:-runs/recipe-cpu3d-general/cpu3d-general.pt}
RECIPES=${RECIPES:-runs}                  # where the recipes' folders recipe-NAME are (the stage1 variants)
THREADS=${THREADS:-1}
VARIANTS=${VARIANTS:-"base silhouette all view-space rotation"}

flags_of() {
  case "$1" in
    base) echo "" ;;
    silhouette) echo "--silhouette-input" ;;
    view-space) echo "--view-space" ;;
    rotation) echo "--random-rotation" ;;
    all|all-broad) echo "--silhouette-input --view-space --random-rotation" ;;
    broad|2d-base) echo "" ;;
    2d-levers) echo "--silhouette-input --random-rotation" ;;
    *) echo "error: unknown variant $1 (base, silhouette, view-space, rotation, all, broad, all-broad, 2d-base, 2d-levers)" >&2; exit 2 ;;
  esac
}

supervision_of() { case "$1" in 2d-*) echo 2d ;; *) echo 3d ;; esac; }
steps_of() { case "$1" in 2d-*) echo "$STEPS2D" ;; *) echo "$STEPS" ;; esac; }

data_of() { case "$1" in *broad) echo "$BROAD" ;; *) echo "$DATA" ;; esac; }

ended() { [ -f "$1/train.json" ] && python -c "import json,sys; sys.exit(0 if 'stop' in json.load(open('$1/train.json')) else 1)"; }

train() {
  mkdir -p "$OUT"
  for v in $VARIANTS; do
    run="$OUT/$v"
    if ended "$run"; then echo "$v: trained"; continue; fi
    resume=(); [ -d "$run" ] && resume=(--resume)
    steps=$(steps_of "$v")
    # shellcheck disable=SC2046
    python -m model.train --data "$(data_of "$v")" --supervision "$(supervision_of "$v")" --profile cpu --out "$run" \
      $(flags_of "$v") --steps "$steps" --lr-decay "$((steps * 3 / 4)):$steps" --val-every "$((steps / 3))" --patience 12 \
      --threads "$THREADS" --no-progress "${resume[@]}" >> "$run.log" 2>&1
    tail -n 1 "$run.log"
  done
}

evaluate() {
  for v in $VARIANTS; do
    run="$OUT/$v"
    if [ "$v" = shipped ] || [ "$v" = shipped-2d ]; then   # a shipped checkpoint on the same objects (not trained here)
      mkdir -p "$run" && ln -sfn "$(pwd)/checkpoints/$([ "$v" = shipped ] && echo cpu3d || echo cpu2d).pt" "$run/best.pt"
    elif [ "$v" = stage1 ] || [ "$v" = stage1-general ]; then
      ckpt="$RECIPES/recipe-$([ "$v" = stage1 ] && echo cpu3d || echo cpu3d-general)/1-scratch/best.pt"
      ended "$(dirname "$ckpt")" || { echo "$v: $ckpt not trained yet (python -m model.recipe ... --until 1-scratch)"; continue; }
      mkdir -p "$run" && ln -sfn "$(realpath "$ckpt")" "$run/best.pt"
    elif [ "$v" = general ]; then
      [ -f "$GENERAL" ] || { echo "general: no $GENERAL yet (python -m model.recipe cpu3d-general)"; continue; }
      mkdir -p "$run" && ln -sfn "$(realpath "$GENERAL")" "$run/best.pt"
    else
      ended "$run" || { echo "$v: not trained yet"; continue; }
    fi
    for set in test:"$DATA":test holdout:"$HOLDOUT":holdout outside:"$OUTSIDE":all; do
      IFS=: read -r name data split <<< "$set"
      case "$v" in *2d*) [[ " $SETS2D " == *" $name "* ]] || continue ;; esac
      dest="$run/eval-$name"
      [ -f "$dest/recon.json" ] && continue
      [ -d "$data" ] || { echo "$v: no $data, $name skipped"; continue; }
      how=()
      # shellcheck disable=SC2206
      case "$v" in *2d*) how=($EVAL2D) ;; esac   # (the 2D variants' rows hold their PSNR too)
      python -m eval.recon --data "$data" --split "$split" --checkpoint "$run/best.pt" --out "$dest" \
        --iou-only --meshes 0 --carve --points 50000 "${how[@]}" > "$dest.log" 2>&1 || { echo "$v $name failed: $dest.log"; continue; }
      echo "$v $name: measured"
    done
  done
}

case "${1:-}" in
  train) train ;;
  evaluate) evaluate ;;
  table) python -m eval.ablation "$OUT" $VARIANTS ;;
  *) echo "usage: bash scripts/ablation.sh train|evaluate|table" >&2; exit 2 ;;
esac
