#!/usr/bin/env bash
# Measurements recorded in docs/RESULTS.md; logs in results/logs/. Each argument names one step
# (default: all, in this order): bench recon3d nbv3d analyse3d tune3d tune3d-12 nbv3d-tuned nbv3d-10 nbv3d-oracle3 nbv3d-val-antipodal xcheck nbv3d-full tune3d-21 bench-oracle spin nbv3d-full-s7 nbv3d-first5-s7 nbv3d-full-s8 recon2d nbv2d train2d-s8 recon2d-s8 nbv2d-s8 recon2d-full-s8 nbv2d-20x3-s8 train3d-s9 nbv3d-full-s9 recon3d-s9 tune3d-21-s9 train3d-s10 recon3d-s10-val recon3d-s10-test nbv3d-full-s10 probe40 tune3d-fresh60 tune3d-fresh60-wide nbv3d-test-fresh60-candidate tune2d-fresh20 extra800 train3d-s12 recon3d-s12-val recon3d-s12-test nbv3d-full-s12 train2d-s12 tune3d-fresh60-s12 recon2d-full-s12 nbv2d-20x3-s12 extra2000 train3d-s14 recon3d-s14-val recon3d-s14-test nbv3d-full-s14 tune3d-ensemble-s15 tune3d-ablations-s15 tune3d-true-error-s15 nbv3d-ablations-s15 tune2d-s15 nbv2d-20x10-s15 tune3d-probe-s16 tune3d-features-s16 learn-s16 nbv3d-scorer-s16 tune2d-probe-s16 tune2d-features-s16 learn2d-s16 nbv2d-scorer-s16 nbv2d-even-odd-s16 tune3d-fresh5-s17 tune3d-probe-again-s17 tune3d-tune60-s17 decisions-s17 learn-s17 evaluate-s17 learn-per-step-s17 nbv3d-scorer-s17 nbv3d-scorer-s16-again-s17 tune2d-probe-again-s17 learn-s18 nbv3d-scorer-s18 tune3d-replay-s18 decisions-s18 learn-features-s18 learn-z19-s18 nbv3d-scorer-z19-s18 tune2d-replay-s18 learn2d-s18 nbv2d-scorer-s18
set -uo pipefail
cd "$(dirname "$0")/.."
mkdir -p results/logs
compare2d_candidate() {  # RUN NAME: a 2D candidate run against session 16's 2D scorer, random, even and odd, IoU and PSNR
  local run=$1 name=$2 m a src
  for m in iou psnr; do
    python3 -m nbv.compare docs/results/nbv2d-scorer-s16 "$run" --policies candidate --metric $m \
      > results/logs/compare2d-scorer-$name-vs-s16-$m.txt 2>&1
    for a in random even odd; do
      src=docs/results/nbv2d-20x10-s15; [ $a = random ] || src=docs/results/nbv2d-even-odd-s16
      python3 -m nbv.compare $src "$run" --policies candidate --a-policy $a --metric $m \
        > results/logs/compare2d-scorer-$name-vs-$a-$m.txt 2>&1
    done
  done
}
example_policy_vs_s29() {  # FUNCTION RUN: examples/policies.py:FUNCTION on the test split into results/RUN (log
  # results/logs/RUN.log), then against session 29's random, candidate, even and odd rows (compare-FUNCTION-vs-POLICY.txt,
  # _ written -)
  local fn=$1 run=$2 a
  python3 -m nbv.run --policies examples/policies.py:$fn --out results/$run > results/logs/$run.log 2>&1
  for a in random candidate even odd; do
    python3 -m nbv.compare docs/results/nbv-default-s29 results/$run --policies $fn --a-policy $a \
      > results/logs/compare-${fn//_/-}-vs-$a.txt 2>&1
  done
}
F19=u_tuned,u_paper,u_sil,u_depth,silhouette,boundary,surface,haze,hull,hull_excess,hull_gap,min_dist,mean_dist,min_antipode_dist,elevation,u_q90,hull_depth,outline,depth_edges   # the 19 features of sessions 18-20 (the shipped scorers')
split_tune60() {  # SUFFIX: abc-tune's 60 replayed parts as the two files of before, the first 20 (tune20, fitted on in
  # session 20) and the other 40, exported to docs/results/decisions-SUFFIX
  local x=$1 f k
  rm -rf results/tune2d-tune20-psnr-$x results/tune2d-tune40-psnr-$x
  mkdir -p results/tune2d-tune20-psnr-$x/episodes results/tune2d-tune40-psnr-$x/episodes
  for f in results/tune2d-tune60-psnr-s20-$x/episodes/*.json; do
    if [ -e results/tune2d-tune20-psnr-s19/episodes/$(basename $f) ]; then cp $f results/tune2d-tune20-psnr-$x/episodes/
    else cp $f results/tune2d-tune40-psnr-$x/episodes/; fi
  done
  for k in tune20 tune40; do
    python3 -m nbv.learn --train results/tune2d-$k-psnr-$x --export docs/results/decisions-$x/tune2d-$k-psnr.npz
  done
}
nbv2d_scorer() {  # SCORER NAME: a 2D scorer on the test split (candidate, 20 x 10) into results/nbv2d-scorer-NAME, compared
  # with session 16's scorer, random, even, odd and the shipped one (session 20's), IoU and PSNR
  local scorer=$1 name=$2 m
  python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu2d.pt --split test --scorer $scorer \
    --policies candidate --inits 10 --budget 4 --out results/nbv2d-scorer-$name > results/logs/nbv2d-scorer-$name.log 2>&1
  compare2d_candidate results/nbv2d-scorer-$name $name
  for m in iou psnr; do
    python3 -m nbv.compare docs/results/nbv2d-scorer-both-2-s20 results/nbv2d-scorer-$name --policies candidate --metric $m \
      > results/logs/compare2d-scorer-$name-vs-both-2-s20-$m.txt 2>&1
  done
}
fresh_run() {  # DATA BASE POLICIES SCORER OUT: a 2D run on DATA (all 20 parts x 10 inits, budget 4); a scorer run's
  # candidate is compared with the baseline run's (BASE) candidate, random, even and odd, IoU and PSNR
  local data=$1 base=$2 policies=$3 scorer=$4 out=$5 m a
  python3 -m nbv.run --data $data --checkpoint checkpoints/cpu2d.pt --split all --objects 20 --scorer $scorer \
    --policies $policies --inits 10 --budget 4 --out $out > results/logs/$(basename $out).log 2>&1
  for m in iou psnr; do
    for a in candidate random even odd; do
      [ $out = $base ] && [ $a = candidate ] && continue
      python3 -m nbv.compare $base $out --policies candidate --a-policy $a --metric $m \
        > results/logs/compare-$(basename $out)-vs-$a-$m.txt 2>&1
    done
  done
}
fresh7_run() { fresh_run data/abc-fresh7 results/nbv2d-fresh7-s23 "$@"; }  # POLICIES SCORER OUT (session 23's set)
fresh8_run() { fresh_run data/abc-fresh8 results/nbv2d-fresh8-s24 "$@"; }  # POLICIES SCORER OUT (session 24's set)
steps=("$@"); [ ${#steps[@]} -eq 0 ] && steps=(bench recon3d nbv3d analyse3d tune3d tune3d-12 nbv3d-tuned nbv3d-10 nbv3d-oracle3 nbv3d-val-antipodal xcheck nbv3d-full tune3d-21 bench-oracle spin nbv3d-full-s7 nbv3d-first5-s7 nbv3d-full-s8 recon2d nbv2d train2d-s8 recon2d-s8 nbv2d-s8 recon2d-full-s8 nbv2d-20x3-s8 train3d-s9 nbv3d-full-s9 recon3d-s9 tune3d-21-s9 train3d-s10 recon3d-s10-val recon3d-s10-test nbv3d-full-s10 probe40 tune3d-fresh60 tune3d-fresh60-wide nbv3d-test-fresh60-candidate tune2d-fresh20 extra800 train3d-s12 recon3d-s12-val recon3d-s12-test nbv3d-full-s12 train2d-s12 tune3d-fresh60-s12 recon2d-full-s12 nbv2d-20x3-s12 extra2000 train3d-s14 recon3d-s14-val recon3d-s14-test nbv3d-full-s14 tune3d-ensemble-s15 tune3d-ablations-s15 tune3d-true-error-s15 nbv3d-ablations-s15 tune2d-s15 nbv2d-20x10-s15 tune3d-probe-s16 tune3d-features-s16 learn-s16 nbv3d-scorer-s16 tune2d-probe-s16 tune2d-features-s16 learn2d-s16 nbv2d-scorer-s16 nbv2d-even-odd-s16 tune3d-fresh5-s17 tune3d-probe-again-s17 tune3d-tune60-s17 decisions-s17 learn-s17 evaluate-s17 learn-per-step-s17 nbv3d-scorer-s17 nbv3d-scorer-s16-again-s17 tune2d-probe-again-s17 learn-s18 nbv3d-scorer-s18 tune3d-replay-s18 decisions-s18 learn-features-s18 learn-z19-s18 nbv3d-scorer-z19-s18 tune2d-replay-s18 learn2d-s18 nbv2d-scorer-s18)
for s in "${steps[@]}"; do
  case "$s" in
    bench)
      python3 -m render.bench --objects 4 > results/logs/render_bench.txt 2>&1
      python3 -m model.bench --iou-chunks 65536,16384,8192,4096 > results/logs/model_bench.txt 2>&1
      python3 -m nbv.bench --episodes 4 --budget 4 > results/logs/nbv_bench.txt 2>&1
      python3 -m nbv.bench_iou --episodes 4 --margins 0.05,0.1,0.2,0.3 > results/logs/bench_iou.txt 2>&1 ;;
    recon3d)
      python3 -m eval.recon --data data/abc --checkpoint checkpoints/cpu3d.pt --split test \
        --out results/recon --mc-resolution 32 > results/logs/recon.txt 2>&1 ;;
    nbv3d)
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu3d.pt --split test \
        --policies candidate,gradient,random,even,odd,oracle --objects 6 --inits 2 --budget 5 \
        --iou-points 20000 --oracle-points 5000 --out results/nbv-6x2 > results/logs/nbv_run.txt 2>&1 ;;
    analyse3d)
      python3 -m eval.analyse results/nbv-6x2 --episodes 4 --gradient-episodes 1 > results/logs/analyse.txt 2>&1
      python3 -m eval.report results/nbv-6x2 >> results/logs/analyse.txt 2>&1 ;;
    tune3d)
      python3 -m nbv.tune --data data/abc --checkpoint checkpoints/cpu3d.pt --objects 3 --budget 3 \
        --out results/tune > results/logs/tune.txt 2>&1 ;;
    tune3d-12)
      python3 -m nbv.tune --data data/abc --checkpoint checkpoints/cpu3d.pt --objects 12 --budget 4 \
        --out results/tune-12x3 > results/logs/tune-12x3.txt 2>&1 ;;
    nbv3d-tuned)
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu3d.pt --split test \
        --policies candidate,gradient,random,even,odd,oracle --inits 2 --budget 5 --iou-points 20000 \
        --preset tuned-3d --out results/nbv-20x2-tuned > results/logs/nbv-20x2-tuned.txt 2>&1 ;;
    nbv3d-10)  # the default protocol (10 inits, 100k IoU points) for the policies that fit a session
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu3d.pt --split test \
        --policies candidate,random,even,odd --inits 10 --budget 5 --preset tuned-3d \
        --out results/nbv-20x10-v3 > results/logs/nbv-20x10-v3.log 2>&1
      python3 -m eval.view_angles results/nbv-20x10-v3 > results/logs/view_angles-20x10-v3.txt 2>&1 ;;
    nbv3d-oracle3)  # the oracle on the first 3 objects of the nbv3d-10 folder (gap share)
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu3d.pt --split test \
        --policies oracle --objects 3 --inits 10 --budget 5 --preset tuned-3d \
        --out results/nbv-20x10-v3 > results/logs/nbv-20x10-v3-oracle3.log 2>&1 ;;
    nbv3d-val-antipodal)  # the antipode hypothesis, on validation (docs/RESULTS.md)
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu3d.pt --split val \
        --policies candidate,candidate_antipodal,random --inits 2 --budget 5 --preset tuned-3d \
        --out results/nbv-val-21x2-antipodal > results/logs/nbv-val-21x2-antipodal.log 2>&1
      python3 -m eval.view_angles results/nbv-val-21x2-antipodal > results/logs/view_angles-val-21x2.txt 2>&1 ;;
    xcheck)  # session 5's random episodes (other machine, exact IoU) rerun here, exact and banded IoU
      python3 -m nbv.run --policies random --objects 3 --inits 10 --preset tuned-3d --iou-margin 0.5 \
        --out results/nbv-xcheck-exact > results/logs/nbv-xcheck-exact.log 2>&1
      python3 -m nbv.run --policies random --objects 3 --inits 10 --preset tuned-3d \
        --out results/nbv-xcheck-banded > results/logs/nbv-xcheck-banded.log 2>&1
      { python3 -m nbv.compare docs/results/nbv-20x10-v3 results/nbv-xcheck-exact
        python3 -m nbv.compare results/nbv-xcheck-exact results/nbv-xcheck-banded; } > results/logs/xcheck.txt 2>&1 ;;
    nbv3d-full)  # the whole default benchmark: nbv.run's defaults (six policies, 20 x 10) with the tuned preset
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d \
        --out results/nbv-default-s6 > results/logs/nbv-default-s6.log 2>&1 ;;
    tune3d-21)  # re-tuning for the step-6000 checkpoint: every validation object, 4 decisions each
      python3 -m nbv.tune --data data/abc --checkpoint checkpoints/cpu3d.pt --objects 21 --budget 5 \
        --out results/tune-21x4-s6 > results/logs/tune-21x4-s6.txt 2>&1 ;;
    bench-oracle)  # exact vs screened oracle on 40 decisions (the band screen is nbv.run's default)
      python3 -m nbv.bench_oracle --episodes 10 --screens 2000,5000 --finalists 1,2,3,4,6 > results/logs/bench_oracle.txt 2>&1 ;;
    spin)  # the network right after a Mitsuba render vs after an idle pause (why the oracle renders its captures first)
      python3 -m nbv.bench_oracle --spin > results/logs/spin.txt 2>&1 ;;
    nbv3d-full-s7)  # the whole default benchmark again with session 7's defaults (band-screened oracle), then vs session 6
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d \
        --out results/nbv-default-s7 > results/logs/nbv-default-s7.log 2>&1
      { python3 -m nbv.compare docs/results/nbv-default-s6 results/nbv-default-s7 --policies oracle
        python3 -m nbv.compare docs/results/nbv-default-s6 results/nbv-default-s7 --policies candidate,gradient,random,even,odd
      } > results/logs/compare-s6-s7.txt 2>&1 ;;
    nbv3d-first5-s7)  # the first 5 test objects of nbv3d-full-s7 again, with the oracle's captures rendered first
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --objects 5 \
        --out results/nbv-default-s7-first5 > results/logs/nbv-default-s7-first5.log 2>&1
      python3 -m nbv.compare results/nbv-default-s7 results/nbv-default-s7-first5 > results/logs/compare-s7-first5.txt 2>&1 ;;
    nbv3d-full-s8)  # the whole default benchmark with session 8's shared first views and the oracle's prefetch, then vs session 7
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d \
        --out results/nbv-default-s8 > results/logs/nbv-default-s8.log 2>&1
      python3 -m nbv.compare results/nbv-default-s7 results/nbv-default-s8 > results/logs/compare-s7-s8.txt 2>&1 ;;
    recon2d)
      python3 -m eval.recon --data data/abc --checkpoint checkpoints/cpu2d.pt --split test --objects 3 \
        --out results/recon2d --mc-resolution 32 --meshes 2 --points 20000 --psnr-views 10 > results/logs/recon2d.txt 2>&1 ;;
    nbv2d)
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu2d.pt --split test \
        --policies candidate,random,even,odd --objects 4 --inits 1 --budget 4 \
        --iou-points 20000 --out results/nbv2d > results/logs/nbv2d.txt 2>&1 ;;
    train2d-s8)  # the shipped 2D checkpoint trained further on both cores (session 8); best.pt becomes checkpoints/cpu2d.pt
      python3 -m model.train --data data/abc --supervision 2d --profile cpu --out runs/cpu2d-s8 --init checkpoints/cpu2d.pt \
        --steps 2800 --lr-decay 1400:2800 --max-minutes 62 --val-every 250 --threads 2 --no-progress > results/logs/train2d-s8.log 2>&1 ;;
    recon2d-s8)  # recon2d's protocol with the session-8 2D checkpoint
      python3 -m eval.recon --data data/abc --checkpoint checkpoints/cpu2d.pt --split test --objects 3 \
        --out results/recon2d-s8 --mc-resolution 32 --meshes 2 --points 20000 --psnr-views 10 > results/logs/recon2d-s8.txt 2>&1 ;;
    recon2d-full-s8)  # the protocol on the whole test split (20 objects x 20 non-input target views x 200 pixels, 100k IoU points)
      python3 -m eval.recon --data data/abc --checkpoint checkpoints/cpu2d.pt --split test \
        --out results/recon2d-full-s8 --mc-resolution 32 --meshes 2 > results/logs/recon2d-full-s8.txt 2>&1 ;;
    nbv2d-20x3-s8)  # the 2D setting's policies on the whole test split, 3 inits, nbv.run's other defaults (100k IoU points)
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu2d.pt --split test \
        --policies candidate,random,even,odd --inits 3 --budget 4 --out results/nbv2d-20x3-s8 > results/logs/nbv2d-20x3-s8.txt 2>&1 ;;
    nbv2d-s8)  # nbv2d's protocol with the session-8 2D checkpoint
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu2d.pt --split test \
        --policies candidate,random,even,odd --objects 4 --inits 1 --budget 4 \
        --iou-points 20000 --out results/nbv2d-s8 > results/logs/nbv2d-s8.txt 2>&1 ;;
    train3d-s9)  # the shipped 3D checkpoint trained further on both cores (session 9): constant rate, then cosine decay
      python3 -m model.train --data data/abc --supervision 3d --profile cpu --out runs/cpu3d-s9 --init checkpoints/cpu3d.pt \
        --steps 12000 --lr-decay 4000:12000 --max-minutes 70 --val-every 500 --patience 12 --threads 2 --no-progress > results/logs/train3d-s9.log 2>&1 ;;
    recon3d-s9)  # the shipped 3D checkpoint of session 8 and train3d-s9's best.pt, validation (to choose) and test, eval.recon's protocol
      git show 6e20b33:checkpoints/cpu3d.pt > runs/cpu3d-s9/init.pt   # the checkpoint shipped before session 9
      for split in val test; do
        python3 -m eval.recon --data data/abc --checkpoint runs/cpu3d-s9/init.pt --split $split \
          --out results/recon-$split-s8ckpt --mc-resolution 32 > results/logs/recon-$split-s8ckpt.txt 2>&1
        python3 -m eval.recon --data data/abc --checkpoint runs/cpu3d-s9/best.pt --split $split \
          --out results/recon-$split-s9 --mc-resolution 32 > results/logs/recon-$split-s9.txt 2>&1
      done ;;
    nbv3d-full-s9)  # the whole default benchmark with the session-9 3D checkpoint (checkpoints/cpu3d.pt since session 9)
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --out results/nbv-default-s9 \
        > results/logs/nbv-default-s9.log 2>&1 ;;
    tune3d-21-s9)  # does the session-9 checkpoint want other uncertainty exponents? every validation object, 4 decisions each
      python3 -m nbv.tune --data data/abc --checkpoint checkpoints/cpu3d.pt --objects 21 --budget 5 \
        --out results/tune-21x4-s9 > results/logs/tune-21x4-s9.txt 2>&1 ;;
    train3d-s10)  # the session-9 checkpoint trained further (session 10) from a lower peak rate, so the restart does not undo it
      python3 -m model.train --data data/abc --supervision 3d --profile cpu --out runs/cpu3d-s10 --init checkpoints/cpu3d.pt \
        --lr 3e-4 --steps 10000 --lr-decay 2000:10000 --max-minutes 60 --val-every 500 --patience 12 --threads 2 --no-progress \
        > results/logs/train3d-s10.log 2>&1 ;;
    recon3d-s10-val|recon3d-s10-test)  # train3d-s10's best.pt, eval.recon's protocol: validation to choose, test once shipped
      split=${s#recon3d-s10-}
      python3 -m eval.recon --data data/abc --checkpoint runs/cpu3d-s10/best.pt --split $split \
        --out results/recon-$split-s10 --mc-resolution 32 > results/logs/recon-$split-s10.txt 2>&1 ;;
    nbv3d-full-s10)  # the whole default benchmark with the session-10 3D checkpoint
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --out results/nbv-default-s10 \
        > results/logs/nbv-default-s10.log 2>&1 ;;
    probe40)  # 40 fresh procedural parts (generator seed 1, none in data/abc): is the test split's candidate-random typical?
      python3 -m render.build_abc --out data/abc-probe --objects 40 --seed 1 --workers 1 > results/logs/build-probe.log 2>&1
      python3 -m nbv.run --data data/abc-probe --checkpoint checkpoints/cpu3d.pt --split all \
        --policies candidate,random,even,odd --inits 5 --budget 5 --preset tuned-3d \
        --out results/nbv-probe40 > results/logs/nbv-probe40.log 2>&1 ;;
    tune3d-fresh60)  # session 11: tuning on 60 fresh parts (generator seed 2, in none of data/abc, data/abc-probe), held-out folds
      python3 -m render.build_abc --out data/abc-tune --objects 60 --seed 2 --workers 1 > results/logs/build-tune.log 2>&1
      python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu3d.pt --split all --objects 60 --budget 5 \
        --out results/tune-fresh60-s10 > results/logs/tune-fresh60-s10.log 2>&1 ;;
    tune3d-fresh60-wide)  # its best lies on the grid's edge (lambda_s = 4, lambda_u = 1): a wider grid, reusing its measured gains
      python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu3d.pt --split all --objects 60 --budget 5 \
        --search "lambda_s=2,4,8,16,32;lambda_u=0.25,0.5,1,2;lambda_t=2,8;lambda_d=0.2,0.5,2;lam=0" \
        --gains-from results/tune-fresh60-s10 --out results/tune-fresh60-wide-s10 > results/logs/tune-fresh60-wide-s10.log 2>&1 ;;
    nbv3d-test-fresh60-candidate)  # does the written preset (tuned-3d but lambda_t 2) choose session 10's views on the test split too?
      python3 -m nbv.run --preset results/tune-fresh60-s10/preset.json --policies candidate \
        --out results/nbv-test-fresh60-candidate > results/logs/nbv-test-fresh60-candidate.log 2>&1
      python3 -m nbv.compare results/nbv-default-s10 results/nbv-test-fresh60-candidate --policies candidate \
        > results/logs/compare-fresh60-candidate.txt 2>&1 ;;
    tune2d-fresh20)  # the 2D setting (candidate below random in IoU with paper-2d): its exponents searched on 20 of the fresh parts
      python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu2d.pt --split all --objects 20 --budget 4 \
        --out results/tune2d-fresh20 > results/logs/tune2d-fresh20.log 2>&1 ;;
    extra800)  # session 12: 800 more procedural parts (generator seed 3, in none of data/abc, -probe, -tune) to train on
      python3 -m render.build_abc --out data/abc-extra --objects 800 --seed 3 --workers 2 > results/logs/build-extra.log 2>&1 ;;
    train3d-s12)  # the session-10 checkpoint trained further on the default train split plus those 800 parts (959 objects)
      python3 -m model.train --data data/abc --extra-data data/abc-extra --supervision 3d --profile cpu --out runs/cpu3d-s12 \
        --init checkpoints/cpu3d.pt --lr 5e-4 --steps 14000 --lr-decay 3000:14000 --max-minutes 80 --val-every 500 \
        --patience 12 --threads 2 --no-progress > results/logs/train3d-s12.log 2>&1 ;;
    recon3d-s12-val)  # train3d-s12's best.pt, eval.recon's protocol on validation (to choose against session 10's)
      python3 -m eval.recon --data data/abc --checkpoint runs/cpu3d-s12/best.pt --split val \
        --out results/recon-val-s12 --mc-resolution 32 > results/logs/recon-val-s12.txt 2>&1 ;;
    recon3d-s12-test)  # the session-12 checkpoint (shipped since, chosen on validation) on the test split, eval.recon's protocol
      python3 -m eval.recon --data data/abc --checkpoint checkpoints/cpu3d.pt --split test \
        --out results/recon-test-s12 --mc-resolution 32 > results/logs/recon-test-s12.txt 2>&1 ;;
    nbv3d-full-s12)  # the whole default benchmark with the session-12 3D checkpoint, then against session 10's run
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --out results/nbv-default-s12 \
        > results/logs/nbv-default-s12.log 2>&1
      python3 -m nbv.compare results/nbv-default-s10 results/nbv-default-s12 > results/logs/compare-s10-s12.txt 2>&1 ;;
    train2d-s12)  # the shipped 2D checkpoint trained further with the 800 extra parts' renderings (images only: still the 2D setting)
      python3 -m model.train --data data/abc --extra-data data/abc-extra --supervision 2d --profile cpu --out runs/cpu2d-s12 \
        --init checkpoints/cpu2d.pt --steps 6000 --lr-decay 2000:6000 --max-minutes 600 --val-every 500 --patience 12 \
        --threads 2 --no-progress > results/logs/train2d-s12.log 2>&1 ;;
    tune3d-fresh60-s12)  # the session-12 checkpoint's uncertainty exponents searched on the 60 fresh parts (resumes)
      python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu3d.pt --split all --objects 60 --budget 5 \
        --out results/tune-fresh60-s12 > results/logs/tune-fresh60-s12.log 2>&1 ;;
    recon2d-full-s12)  # recon2d-full-s8's protocol with the session-13 2D checkpoint (trained by train2d-s12)
      python3 -m eval.recon --data data/abc --checkpoint checkpoints/cpu2d.pt --split test \
        --out results/recon2d-full-s12 --mc-resolution 32 --meshes 2 > results/logs/recon2d-full-s12.txt 2>&1 ;;
    nbv2d-20x3-s12)  # nbv2d-20x3-s8's protocol with the session-13 2D checkpoint
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu2d.pt --split test \
        --policies candidate,random,even,odd --inits 3 --budget 4 --out results/nbv2d-20x3-s12 > results/logs/nbv2d-20x3-s12.txt 2>&1 ;;
    extra2000)  # 2000 more procedural parts (generator seed 4, in none of the other sets) for the next 3D round (resumes)
      python3 -m render.build_abc --out data/abc-extra2 --objects 2000 --seed 4 --workers 2 > results/logs/build-extra2.log 2>&1 ;;
    train3d-s14)  # the session-12 checkpoint trained further with both extra sets (159 + 800 + 2000 = 2959 objects)
      python3 -m model.train --data data/abc --extra-data data/abc-extra --extra-data data/abc-extra2 --supervision 3d \
        --profile cpu --out runs/cpu3d-s14 --init checkpoints/cpu3d.pt --lr 5e-4 --steps 10000 --lr-decay 2000:10000 \
        --max-minutes 60 --val-every 500 --patience 12 --threads 2 --no-progress > results/logs/train3d-s14.log 2>&1 ;;
    recon3d-s14-val)  # train3d-s14's best.pt, eval.recon's protocol on validation (to choose against session 12's)
      python3 -m eval.recon --data data/abc --checkpoint runs/cpu3d-s14/best.pt --split val \
        --out results/recon-val-s14 --mc-resolution 32 > results/logs/recon-val-s14.txt 2>&1 ;;
    recon3d-s14-test)  # the shipped checkpoint (after the validation choice) on the test split, eval.recon's protocol
      python3 -m eval.recon --data data/abc --checkpoint checkpoints/cpu3d.pt --split test \
        --out results/recon-test-s14 --mc-resolution 32 > results/logs/recon-test-s14.txt 2>&1 ;;
    tune3d-ensemble-s15)  # epistemic uncertainty: the shipped checkpoint with its three predecessors (s12, s10, s9 of its
      # training chain) as an ensemble, scored on tune3d-fresh60's decisions; 30 parts first (a first read), then all 60 (resumes)
      python3 -m render.build_abc --out data/abc-tune --objects 60 --seed 2 --workers 1 > results/logs/build-tune.log 2>&1
      mkdir -p runs/ensemble
      git show 0cc8e9f:checkpoints/cpu3d.pt > runs/ensemble/cpu3d-s12.pt
      git show f3f685e:checkpoints/cpu3d.pt > runs/ensemble/cpu3d-s10.pt
      git show acdfc5d:checkpoints/cpu3d.pt > runs/ensemble/cpu3d-s9.pt
      for n in 30 60; do
        python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu3d.pt --split all --objects $n --budget 5 \
          --search "lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1" \
          --ensemble runs/ensemble/cpu3d-s12.pt,runs/ensemble/cpu3d-s10.pt,runs/ensemble/cpu3d-s9.pt \
          --out results/tune-ensemble-s15 > results/logs/tune-ensemble-s15-$n.log 2>&1
      done ;;
    tune3d-ablations-s15)  # the paper's ablations (each term off in turn) of paper-3d and tuned-3d on tune3d-ensemble-s15's decisions
      for preset in paper-3d tuned-3d; do
        python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu3d.pt --split all --objects 60 --budget 5 \
          --search "lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1" --gains-from results/tune-ensemble-s15 \
          --ablations $preset --out results/tune-ablations-$preset-s15 > results/logs/tune-ablations-$preset-s15.log 2>&1
      done ;;
    tune3d-true-error-s15)  # what a perfect view-error predictor would gain: each candidate's true view error, same decisions
      python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu3d.pt --split all --objects 60 --budget 5 \
        --search "lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1" --gains-from results/tune-ensemble-s15 \
        --true-error --out results/tune-true-error-s15 > results/logs/tune-true-error-s15.log 2>&1 ;;
    nbv3d-ablations-s15)  # the paper's ablation table on the test split: candidate with each term of tuned-3d off, compared
      # episode by episode with the full preset's candidate episodes of nbv3d-full-s14 (same seeds, same first views)
      for a in no-silhouette no-depth standard-T no-rate-of-change; do
        python3 -m nbv.run --preset tuned-3d:$a --policies candidate --out results/nbv-ablation-$a-s15 \
          > results/logs/nbv-ablation-$a-s15.log 2>&1
        python3 -m nbv.compare docs/results/nbv-default-s14 results/nbv-ablation-$a-s15 --policies candidate \
          > results/logs/compare-ablation-$a-s15.txt 2>&1
      done ;;
    tune2d-s15)  # the 2D checkpoint of session 13 on 20 fresh parts: its exponents, paper-2d's ablations and a perfect view-error predictor
      python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu2d.pt --split all --objects 20 --budget 4 \
        --search "lambda_s=0.5,1;lambda_u=1,4,6;lambda_t=4;lambda_d=0.5,10;lam=0" --ablations paper-2d --true-error \
        --out results/tune2d-s15 > results/logs/tune2d-s15.log 2>&1 ;;
    nbv2d-20x10-s15)  # is the 2D candidate's IoU difference to random at step 2 resolvable? 10 inits (inits 0-2 as nbv2d-20x3-s12)
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu2d.pt --split test \
        --policies candidate,random --inits 10 --budget 4 --out results/nbv2d-20x10-s15 > results/logs/nbv2d-20x10-s15.txt 2>&1 ;;
    nbv3d-full-s14)  # the whole default benchmark with the shipped checkpoint, then against session 12's run (resumes)
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --out results/nbv-default-s14 \
        > results/logs/nbv-default-s14.log 2>&1
      python3 -m nbv.compare results/nbv-default-s12 results/nbv-default-s14 > results/logs/compare-s12-s14.txt 2>&1 ;;
    tune3d-probe-s16)  # training decisions of the learned view scorer: 40 fresh parts (seed 1) x 2 inits, gains, features, true errors
      python3 -m render.build_abc --out data/abc-probe --objects 40 --seed 1 --workers 1 > results/logs/build-probe.log 2>&1
      python3 -m nbv.tune --data data/abc-probe --checkpoint checkpoints/cpu3d.pt --split all --objects 40 --inits 2 --budget 5 \
        --search "lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1" --true-error --features \
        --out results/tune-probe-s16 > results/logs/tune-probe-s16.log 2>&1 ;;
    tune3d-features-s16)  # the view features of tune3d-true-error-s15's 240 decisions (60 fresh parts, seed 2): the scorer's test set
      python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu3d.pt --split all --objects 60 --budget 5 \
        --search "lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1" --gains-from results/tune-true-error-s15 \
        --features --out results/tune-features-s16 > results/logs/tune-features-s16.log 2>&1 ;;
    learn-s16)  # fit on one set of fresh parts, test on the other, both ways (listwise, ridge, the hull feature alone);
      # feature groups; the shipped scorer from both sets
      mkdir -p results/learn-s16
      for objective in listwise ridge; do
        python3 -m nbv.learn --transform standardise --train results/tune-probe-s16 --test results/tune-features-s16 --objective $objective \
          --out results/learn-s16/probe-to-tune-$objective.json > results/logs/learn-probe-to-tune-$objective-s16.txt 2>&1
        python3 -m nbv.learn --transform standardise --train results/tune-features-s16 --test results/tune-probe-s16 --objective $objective \
          --out results/learn-s16/tune-to-probe-$objective.json > results/logs/learn-tune-to-probe-$objective-s16.txt 2>&1
      done
      python3 -m nbv.learn --transform standardise --train results/tune-probe-s16 --test results/tune-features-s16 --features hull \
        --out results/learn-s16/hull.json > results/logs/learn-hull-s16.txt 2>&1
      for group in "u_tuned,u_paper,u_sil,u_depth,silhouette,boundary,surface,haze" \
                   "u_tuned,min_dist,mean_dist,min_antipode_dist,elevation" "u_tuned,hull,hull_excess,hull_gap"; do
        python3 -m nbv.learn --transform standardise --train results/tune-probe-s16 --test results/tune-features-s16 --features "$group" \
          --out results/learn-s16/group.json >> results/logs/learn-groups-s16.txt 2>&1
      done
      python3 -m nbv.learn --transform standardise --train results/tune-probe-s16,results/tune-features-s16 \
        --out checkpoints/view-scorer.json > results/logs/learn-shipped-s16.txt 2>&1 ;;
    nbv3d-scorer-s16)  # on the test split (candidate, 20 x 10): the hull feature alone, then the shipped scorer, each against
      # session 14's tuned-3d candidate episodes (same seeds: same first views, same candidate pools at step 2)
      for scorer in hull view-scorer; do
        file=results/learn-s16/hull.json; [ $scorer = view-scorer ] && file=checkpoints/view-scorer.json
        python3 -m nbv.run --preset tuned-3d --scorer $file --policies candidate \
          --out results/nbv-scorer-$scorer-s16 > results/logs/nbv-scorer-$scorer-s16.log 2>&1
        python3 -m nbv.compare docs/results/nbv-default-s14 results/nbv-scorer-$scorer-s16 --policies candidate \
          > results/logs/compare-scorer-$scorer-s16.txt 2>&1
        for a in random even odd oracle; do   # against session 14's baselines, episode by episode
          python3 -m nbv.compare docs/results/nbv-default-s14 results/nbv-scorer-$scorer-s16 --policies candidate \
            --a-policy $a > results/logs/compare-scorer-$scorer-vs-$a-s16.txt 2>&1
        done
      done ;;
    tune2d-probe-s16)  # the same for the 2D checkpoint: training decisions on the 40 probe parts (grid of tune2d-s15)
      python3 -m nbv.tune --data data/abc-probe --checkpoint checkpoints/cpu2d.pt --split all --objects 40 --budget 4 \
        --search "lambda_s=0.5,1;lambda_u=1,4,6;lambda_t=4;lambda_d=0.5,10;lam=0" --features \
        --out results/tune2d-probe-s16 > results/logs/tune2d-probe-s16.log 2>&1 ;;
    tune2d-probe-psnr-s19)  # tune2d-probe-s16's 120 decisions again, now with every candidate's PSNR gain too
      python3 -m nbv.tune --data data/abc-probe --checkpoint checkpoints/cpu2d.pt --split all --objects 40 --budget 4 \
        --search "lambda_s=0.5,1;lambda_u=1,4,6;lambda_t=4;lambda_d=0.5,10;lam=0" --features \
        --out results/tune2d-probe-psnr-s19 > results/logs/tune2d-probe-psnr-s19.log 2>&1 ;;
    tune2d-features-s16)  # test decisions: tune2d-s15's 80 decisions on 20 fresh parts, with features
      python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu2d.pt --split all --objects 20 --budget 4 \
        --search "lambda_s=0.5,1;lambda_u=1,4,6;lambda_t=4;lambda_d=0.5,10;lam=0" --gains-from results/tune2d-s15 --features \
        --out results/tune2d-features-s16 > results/logs/tune2d-features-s16.log 2>&1 ;;
    learn2d-s16)
      python3 -m nbv.learn --transform standardise --train results/tune2d-probe-s16 --test results/tune2d-features-s16 \
        --out results/learn-s16/probe-to-tune-2d.json > results/logs/learn2d-probe-to-tune-s16.txt 2>&1
      python3 -m nbv.learn --transform standardise --train results/tune2d-features-s16 --test results/tune2d-probe-s16 \
        --out results/learn-s16/tune-to-probe-2d.json > results/logs/learn2d-tune-to-probe-s16.txt 2>&1 ;;
    nbv2d-scorer-s16)  # the 2D learned scorer on the test split against nbv2d-20x10-s15's candidate and random episodes
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu2d.pt --split test --scorer results/learn-s16/probe-to-tune-2d.json \
        --policies candidate --inits 10 --budget 4 --out results/nbv2d-scorer-s16 > results/logs/nbv2d-scorer-s16.log 2>&1
      python3 -m nbv.compare results/nbv2d-20x10-s15 results/nbv2d-scorer-s16 --policies candidate \
        > results/logs/compare2d-scorer-s16.txt 2>&1 ;;
    nbv2d-even-odd-s16)  # even and odd with 10 inits for the 2D checkpoint (same seeds), against the 2D scorer's candidate
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu2d.pt --split test --policies even,odd --inits 10 --budget 4 \
        --out results/nbv2d-even-odd-s16 > results/logs/nbv2d-even-odd-s16.log 2>&1
      for a in even odd; do for m in iou psnr; do
        python3 -m nbv.compare results/nbv2d-even-odd-s16 results/nbv2d-scorer-s16 --policies candidate --a-policy $a --metric $m \
          > results/logs/compare2d-scorer-$m-vs-$a-s16.txt 2>&1
      done; done ;;
    tune3d-fresh5-s17)  # more training decisions for the scorer: a third fresh set, 40 parts (seed 5) x 2 inits
      python3 -m render.build_abc --out data/abc-fresh5 --objects 40 --seed 5 --workers 1 > results/logs/build-fresh5.log 2>&1
      python3 -m nbv.tune --data data/abc-fresh5 --checkpoint checkpoints/cpu3d.pt --split all --objects 40 --inits 2 --budget 5 \
        --search "lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1" --true-error --features --out results/tune-fresh5-s17 > results/logs/tune-fresh5-s17.log 2>&1 ;;
    tune3d-probe-again-s17)  # tune3d-probe-s16 again on a fresh machine (its decisions were only local): same numbers?
      python3 -m render.build_abc --out data/abc-probe --objects 40 --seed 1 --workers 1 > results/logs/build-probe.log 2>&1
      python3 -m nbv.tune --data data/abc-probe --checkpoint checkpoints/cpu3d.pt --split all --objects 40 --inits 2 --budget 5 \
        --search "lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1" --true-error --features --out results/tune-probe-s16 > results/logs/tune-probe-s16.log 2>&1 ;;
    tune3d-tune60-s17)  # tune3d-features-s16's decisions in one fresh search (gains, true errors and features at once)
      python3 -m render.build_abc --out data/abc-tune --objects 60 --seed 2 --workers 1 > results/logs/build-tune.log 2>&1
      python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu3d.pt --split all --objects 60 --budget 5 \
        --search "lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1" --true-error --features --out results/tune-features-s16 > results/logs/tune-tune60-s17.log 2>&1 ;;
    decisions-s17)  # the three sets' decisions (features, gains) as committed files: nbv.learn refits from them in seconds
      mkdir -p docs/results/decisions-s17
      for set in probe-s16 features-s16 fresh5-s17; do
        python3 -m nbv.learn --train results/tune-$set --export docs/results/decisions-s17/tune-$set.npz \
          > results/logs/export-$set-s17.txt 2>&1
      done ;;
    learn-s17)  # (session 17's columns: z-scores of the raw features) each set out of sample (fitted on the other two), then the scorer fitted on all three (the new shipped one)
      d=docs/results/decisions-s17; mkdir -p results/learn-s17
      python3 -m nbv.learn --train $d/tune-probe-s16.npz,$d/tune-features-s16.npz --test $d/tune-fresh5-s17.npz \
        --transform standardise --out results/learn-s17/to-fresh5.json > results/logs/learn-to-fresh5-s17.txt 2>&1
      python3 -m nbv.learn --train $d/tune-probe-s16.npz,$d/tune-fresh5-s17.npz --test $d/tune-features-s16.npz \
        --transform standardise --out results/learn-s17/to-tune60.json > results/logs/learn-to-tune60-s17.txt 2>&1
      python3 -m nbv.learn --train $d/tune-features-s16.npz,$d/tune-fresh5-s17.npz --test $d/tune-probe-s16.npz \
        --transform standardise --out results/learn-s17/to-probe.json > results/logs/learn-to-probe-s17.txt 2>&1
      python3 -m nbv.learn --train $d/tune-probe-s16.npz,$d/tune-features-s16.npz,$d/tune-fresh5-s17.npz \
        --transform standardise --out results/learn-s17/view-scorer.json > results/logs/learn-shipped-s17.txt 2>&1 ;;
    evaluate-s17)  # session 16's shipped scorer (fitted on probe and tune60) on the new fresh5 decisions: no fit
      python3 -m nbv.learn --evaluate docs/results/learn-s16/view-scorer-s16.json --test docs/results/decisions-s17/tune-fresh5-s17.npz \
        > results/logs/evaluate-s16-on-fresh5-s17.txt 2>&1 ;;
    learn-per-step-s17)  # one weight vector per step against pooled weights, each set held out in turn
      d=docs/results/decisions-s17
      python3 scripts/learn_per_step.py $d/tune-probe-s16.npz $d/tune-features-s16.npz $d/tune-fresh5-s17.npz \
        > results/logs/learn-per-step-s17.txt 2>&1 ;;
    nbv3d-scorer-s17)  # the three-set scorer on the test split (candidate, 20 x 10) against session 14's episodes
      python3 -m nbv.run --preset tuned-3d --scorer results/learn-s17/view-scorer.json --policies candidate \
        --out results/nbv-scorer-s17 > results/logs/nbv-scorer-s17.log 2>&1
      for a in candidate random even odd oracle; do
        python3 -m nbv.compare docs/results/nbv-default-s14 results/nbv-scorer-s17 --policies candidate \
          --a-policy $a > results/logs/compare-scorer-vs-$a-s17.txt 2>&1
      done ;;
    nbv3d-scorer-s16-again-s17)  # session 16's scorer again on this machine: the machine's share of the difference, and
      # session 17's scorer against session 16's on the same machine, episode by episode
      python3 -m nbv.run --preset tuned-3d --scorer docs/results/learn-s16/view-scorer-s16.json --policies candidate \
        --out results/nbv-scorer-s16-again-s17 > results/logs/nbv-scorer-s16-again-s17.log 2>&1
      python3 -m nbv.compare docs/results/nbv-scorer-view-scorer-s16 results/nbv-scorer-s16-again-s17 --policies candidate \
        > results/logs/compare-scorer-s16-again-vs-s16-s17.txt 2>&1
      python3 -m nbv.compare results/nbv-scorer-s16-again-s17 results/nbv-scorer-s17 --policies candidate \
        > results/logs/compare-scorer-s17-vs-s16-same-machine.txt 2>&1 ;;
    tune2d-probe-again-s17)  # the 2D scorer's training decisions again on this machine, exported; refit and compared
      python3 -m nbv.tune --data data/abc-probe --checkpoint checkpoints/cpu2d.pt --split all --objects 40 --budget 4 \
        --search "lambda_s=0.5,1;lambda_u=1,4,6;lambda_t=4;lambda_d=0.5,10;lam=0" --features \
        --out results/tune2d-probe-s16 > results/logs/tune2d-probe-s16.log 2>&1
      mkdir -p docs/results/decisions-s17
      python3 -m nbv.learn --train results/tune2d-probe-s16 --export docs/results/decisions-s17/tune2d-probe-s16.npz \
        > results/logs/export-tune2d-probe-s17.txt 2>&1
      python3 -m nbv.learn --transform standardise --train docs/results/decisions-s17/tune2d-probe-s16.npz --out results/learn-s17/probe-2d.json \
        > results/logs/learn2d-probe-again-s17.txt 2>&1 ;;
    learn-s18)  # the scorer's columns compared, each set out of sample (fitted on the other two): ranks of the features
      # and ranks plus the products of the six features session 16's fit weighted most; session
      # 17's z-scores are learn-s17's; then the pairs design fitted on all three sets (tried on the test split, not shipped)
      d=docs/results/decisions-s17; mkdir -p results/learn-s18
      pairs=u_tuned,u_depth,silhouette,hull,min_antipode_dist,haze
      for design in rank pairs; do
        extra="--transform rank"; [ $design = pairs ] && extra="--transform rank --interact $pairs"
        python3 -m nbv.learn --train $d/tune-probe-s16.npz,$d/tune-features-s16.npz --test $d/tune-fresh5-s17.npz \
          $extra --out results/learn-s18/$design-to-fresh5.json > results/logs/learn-$design-to-fresh5-s18.txt 2>&1
        python3 -m nbv.learn --train $d/tune-probe-s16.npz,$d/tune-fresh5-s17.npz --test $d/tune-features-s16.npz \
          $extra --out results/learn-s18/$design-to-tune60.json > results/logs/learn-$design-to-tune60-s18.txt 2>&1
        python3 -m nbv.learn --train $d/tune-features-s16.npz,$d/tune-fresh5-s17.npz --test $d/tune-probe-s16.npz \
          $extra --out results/learn-s18/$design-to-probe.json > results/logs/learn-$design-to-probe-s18.txt 2>&1
      done
      python3 scripts/summarise_learn.py results/learn-s17/to-*.json results/learn-s18/*-to-*.json \
        > results/logs/learn-designs-s18.txt 2>&1
      for s in fresh5:tune-fresh5-s17 tune60:tune-features-s16 probe:tune-probe-s16; do   # pairs minus z-scores, same decisions
        python3 scripts/compare_scorers.py results/learn-s17/to-${s%%:*}.json results/learn-s18/pairs-to-${s%%:*}.json \
          $d/${s##*:}.npz >> results/logs/compare-designs-s18.txt 2>&1
      done
      python3 -m nbv.learn --train $d/tune-probe-s16.npz,$d/tune-features-s16.npz,$d/tune-fresh5-s17.npz --transform rank \
        --interact $pairs --out results/learn-s18/view-scorer.json > results/logs/learn-shipped-s18.txt 2>&1 ;;
    nbv3d-scorer-s18)  # the session-18 scorer on the test split (candidate, 20 x 10): against session 14's episodes and,
      # episode by episode on the same machine, against session 17's scorer
      python3 -m nbv.run --preset tuned-3d --scorer results/learn-s18/view-scorer.json --policies candidate \
        --out results/nbv-scorer-s18 > results/logs/nbv-scorer-s18.log 2>&1
      for a in candidate random even odd oracle; do
        python3 -m nbv.compare docs/results/nbv-default-s14 results/nbv-scorer-s18 --policies candidate \
          --a-policy $a > results/logs/compare-scorer-vs-$a-s18.txt 2>&1
      done
      python3 -m nbv.compare docs/results/nbv-scorer-s17 results/nbv-scorer-s18 --policies candidate \
        > results/logs/compare-scorer-s18-vs-s17.txt 2>&1 ;;
    tune3d-replay-s18)  # the three sets' decisions replayed (their measured gains reused) with the session-18 features
      search="lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1"
      for set in probe:probe-s16:40:2 tune:features-s16:60:1 fresh5:fresh5-s17:40:2; do
        IFS=: read -r data from objects inits <<< "$set"
        python3 -m nbv.tune --data data/abc-$data --checkpoint checkpoints/cpu3d.pt --split all --objects $objects \
          --inits $inits --budget 5 --search "$search" --gains-from results/tune-$from --features \
          --out results/tune-$from-s18 > results/logs/tune-$from-s18.log 2>&1
      done ;;
    decisions-s18)  # the replayed decisions (19 features) as committed files
      mkdir -p docs/results/decisions-s18
      for set in probe-s16 features-s16 fresh5-s17; do
        python3 -m nbv.learn --train results/tune-$set-s18 --export docs/results/decisions-s18/tune-$set.npz \
          > results/logs/export-$set-s18.txt 2>&1
      done ;;
    learn-features-s18)  # the 19 features against the 15 of before, each set held out, both designs (z-scores; ranks + pairs)
      d=docs/results/decisions-s18; mkdir -p results/learn-features-s18
      pairs=u_tuned,u_depth,silhouette,hull,min_antipode_dist,haze
      old=u_tuned,u_paper,u_sil,u_depth,silhouette,boundary,surface,haze,hull,hull_excess,hull_gap,min_dist,mean_dist,min_antipode_dist,elevation
      for held in fresh5:fresh5-s17 tune60:features-s16 probe:probe-s16; do
        train=$(for s in probe-s16 features-s16 fresh5-s17; do [ $s != ${held##*:} ] && echo -n "$d/tune-$s.npz,"; done)
        for design in z19:standardise: z15:standardise:old pairs19:rank:pairs pairs15:rank:pairs-old; do
          IFS=: read -r name transform extra <<< "$design"
          args=(--transform $transform)
          case $extra in old) args+=(--features $old) ;; pairs) args+=(--interact $pairs) ;; pairs-old) args+=(--features $old --interact $pairs) ;; esac
          python3 -m nbv.learn --train ${train%,} --test $d/tune-${held##*:}.npz "${args[@]}" \
            --out results/learn-features-s18/$name-to-${held%%:*}.json > results/logs/learn-features-$name-to-${held%%:*}-s18.txt 2>&1
        done
        for pair in z15:z19 pairs15:pairs19; do
          python3 scripts/compare_scorers.py results/learn-features-s18/${pair%%:*}-to-${held%%:*}.json \
            results/learn-features-s18/${pair##*:}-to-${held%%:*}.json $d/tune-${held##*:}.npz >> results/logs/compare-features-s18.txt 2>&1
        done
      done
      python3 scripts/summarise_learn.py results/learn-features-s18/*.json > results/logs/learn-features-s18.txt 2>&1 ;;
    learn-z19-s18)  # the 19-feature z-score scorer (best held out above) fitted on all three sets
      d=docs/results/decisions-s18
      python3 -m nbv.learn --transform standardise --train $d/tune-probe-s16.npz,$d/tune-features-s16.npz,$d/tune-fresh5-s17.npz \
        --out results/learn-features-s18/view-scorer.json > results/logs/learn-z19-shipped-s18.txt 2>&1 ;;
    nbv3d-scorer-z19-s18)  # it on the test split (candidate, 20 x 10): against session 14's episodes and session 17's scorer
      python3 -m nbv.run --preset tuned-3d --scorer results/learn-features-s18/view-scorer.json --policies candidate \
        --out results/nbv-scorer-z19-s18 > results/logs/nbv-scorer-z19-s18.log 2>&1
      for a in candidate random even odd oracle; do
        python3 -m nbv.compare docs/results/nbv-default-s14 results/nbv-scorer-z19-s18 --policies candidate \
          --a-policy $a > results/logs/compare-scorer-z19-vs-$a-s18.txt 2>&1
      done
      python3 -m nbv.compare docs/results/nbv-scorer-s17 results/nbv-scorer-z19-s18 --policies candidate \
        > results/logs/compare-scorer-z19-vs-s17.txt 2>&1 ;;
    tune2d-replay-s18)  # the 2D scorer's training decisions replayed with the 19 features (gains reused), exported
      python3 -m nbv.tune --data data/abc-probe --checkpoint checkpoints/cpu2d.pt --split all --objects 40 --budget 4 \
        --search "lambda_s=0.5,1;lambda_u=1,4,6;lambda_t=4;lambda_d=0.5,10;lam=0" --gains-from results/tune2d-probe-s16 --features \
        --out results/tune2d-probe-s16-s18 > results/logs/tune2d-probe-s16-s18.log 2>&1
      mkdir -p docs/results/decisions-s18
      python3 -m nbv.learn --train results/tune2d-probe-s16-s18 --export docs/results/decisions-s18/tune2d-probe-s16.npz \
        > results/logs/export-tune2d-probe-s18.txt 2>&1 ;;
    learn2d-s18)  # the 2D scorer with 19 features (z-scores) and, as a control, the 15 of before, on the same decisions
      d=docs/results/decisions-s18; mkdir -p results/learn2d-s18
      python3 -m nbv.learn --train $d/tune2d-probe-s16.npz --out results/learn2d-s18/view-scorer-2d.json \
        > results/logs/learn2d-19-s18.txt 2>&1
      python3 -m nbv.learn --train $d/tune2d-probe-s16.npz --features u_tuned,u_paper,u_sil,u_depth,silhouette,boundary,surface,haze,hull,hull_excess,hull_gap,min_dist,mean_dist,min_antipode_dist,elevation \
        --out results/learn2d-s18/view-scorer-2d-15.json > results/logs/learn2d-15-s18.txt 2>&1 ;;
    nbv2d-scorer-s18)  # the 19-feature 2D scorer on the test split (candidate, 10 inits, budget 4) against session 16's
      # 2D scorer and session 15's random episodes of the same seeds, IoU and PSNR
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu2d.pt --split test --scorer results/learn2d-s18/view-scorer-2d.json \
        --policies candidate --inits 10 --budget 4 --out results/nbv2d-scorer-s18 > results/logs/nbv2d-scorer-s18.log 2>&1
      for m in iou psnr; do
        python3 -m nbv.compare docs/results/nbv2d-scorer-s16 results/nbv2d-scorer-s18 --policies candidate --metric $m \
          > results/logs/compare2d-scorer-s18-vs-s16-$m.txt 2>&1
        python3 -m nbv.compare docs/results/nbv2d-20x10-s15 results/nbv2d-scorer-s18 --policies candidate --a-policy random --metric $m \
          > results/logs/compare2d-scorer-s18-vs-random-$m.txt 2>&1
      done ;;
    tune2d-tune20-psnr-s19)  # test decisions with PSNR gains on 20 parts of data/abc-tune (the 2D scorers are fitted on probe)
      python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu2d.pt --split all --objects 20 --budget 4 \
        --search "lambda_s=0.5,1;lambda_u=1,4,6;lambda_t=4;lambda_d=0.5,10;lam=0" --features \
        --out results/tune2d-tune20-psnr-s19 > results/logs/tune2d-tune20-psnr-s19.log 2>&1 ;;
    decisions2d-s19)  # tune2d-probe-psnr-s19's decisions (with PSNR gains) committed
      mkdir -p docs/results/decisions-s19
      python3 -m nbv.learn --train results/tune2d-probe-psnr-s19 --export docs/results/decisions-s19/tune2d-probe-psnr-s19.npz ;;
    learn2d-s19)  # held out (nested object folds) by target, then the three 2D scorers on all 120 decisions
      d=docs/results/decisions-s19/tune2d-probe-psnr-s19.npz; mkdir -p results/learn2d-s19
      python3 scripts/cv_targets.py $d > results/logs/cv-targets-2d-s19.txt 2>&1
      for t in iou psnr both; do
        python3 -m nbv.learn --train $d --target $t --out results/learn2d-s19/$t.json > results/logs/learn2d-$t-s19.txt 2>&1
      done ;;
    nbv2d-scorer-s19)  # the 2D scorer of target ${TARGET2D:-both} on the test split against session 16's 2D scorer and
      # session 15's random episodes of the same seeds, IoU and PSNR
      t=${TARGET2D:-both}
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu2d.pt --split test --scorer results/learn2d-s19/$t.json \
        --policies candidate --inits 10 --budget 4 --out results/nbv2d-scorer-$t-s19 > results/logs/nbv2d-scorer-$t-s19.log 2>&1
      compare2d_candidate results/nbv2d-scorer-$t-s19 $t-s19 ;;
    tune2d-fresh5-psnr-s20)  # 120 more 2D decisions with PSNR gains on data/abc-fresh5's 40 parts (never used in 2D)
      python3 -m nbv.tune --data data/abc-fresh5 --checkpoint checkpoints/cpu2d.pt --split all --objects 40 --budget 4 \
        --search "lambda_s=0.5,1;lambda_u=1,4,6;lambda_t=4;lambda_d=0.5,10;lam=0" --features \
        --out results/tune2d-fresh5-psnr-s20 > results/logs/tune2d-fresh5-psnr-s20.log 2>&1 ;;
    tune2d-tune60-psnr-s20)  # all 60 parts of data/abc-tune (the first 20 reused from tune2d-tune20-psnr-s19: 120 new decisions)
      python3 -m nbv.tune --data data/abc-tune --checkpoint checkpoints/cpu2d.pt --split all --objects 60 --budget 4 \
        --search "lambda_s=0.5,1;lambda_u=1,4,6;lambda_t=4;lambda_d=0.5,10;lam=0" --features --gains-from results/tune2d-tune20-psnr-s19 \
        --out results/tune2d-tune60-psnr-s20 > results/logs/tune2d-tune60-psnr-s20.log 2>&1 || continue
      # the 40 parts new to it (tune20's 20 are committed already), exported on their own and held out for the shipped 2D scorer
      rm -rf results/tune2d-tune40-psnr-s20; mkdir -p results/tune2d-tune40-psnr-s20/episodes
      for f in results/tune2d-tune60-psnr-s20/episodes/*.json; do
        [ -e results/tune2d-tune20-psnr-s19/episodes/$(basename $f) ] || cp $f results/tune2d-tune40-psnr-s20/episodes/
      done
      python3 -m nbv.learn --train results/tune2d-tune40-psnr-s20 --export docs/results/decisions-s20/tune2d-tune40-psnr-s20.npz
      for sc in checkpoints/view-scorer-2d.json docs/results/learn2d-s16/probe-to-tune-2d.json docs/results/learn2d-s19/both.json; do
        python3 -m nbv.learn --evaluate $sc --test docs/results/decisions-s20/tune2d-tune40-psnr-s20.npz \
          > results/logs/eval-tune40-$(basename $sc .json)-s20.txt 2>&1
      done ;;
    decisions2d-s20)  # tune2d-fresh5-psnr-s20's decisions committed
      mkdir -p docs/results/decisions-s20
      python3 -m nbv.learn --train results/tune2d-fresh5-psnr-s20 --export docs/results/decisions-s20/tune2d-fresh5-psnr-s20.npz ;;
    cv2d-s20)  # the targets held out on all 300 2D decisions with PSNR gains (object folds), and fitted on the 240 of
      # probe + fresh5, scored on the 60 of tune20
      pool=docs/results/decisions-s19/tune2d-probe-psnr-s19.npz,docs/results/decisions-s20/tune2d-fresh5-psnr-s20.npz
      python3 scripts/cv_targets.py $pool,docs/results/decisions-s19/tune2d-tune20-psnr-s19.npz --targets iou,psnr,both,both:2,both:3 \
        > results/logs/cv2d-pooled-s20.txt 2>&1
      python3 scripts/cv_targets.py $pool --targets iou,psnr,both,both:2,both:3 --test docs/results/decisions-s19/tune2d-tune20-psnr-s19.npz \
        > results/logs/cv2d-to-tune20-s20.txt 2>&1 ;;
    learn2d-s20)  # the 2D scorer of target ${TARGET2D:?} fitted on all 300 decisions
      t=${TARGET2D:?}; mkdir -p results/learn2d-s20
      python3 -m nbv.learn --train docs/results/decisions-s19/tune2d-probe-psnr-s19.npz,docs/results/decisions-s20/tune2d-fresh5-psnr-s20.npz,docs/results/decisions-s19/tune2d-tune20-psnr-s19.npz \
        --target $t --out results/learn2d-s20/${t/:/-}.json > results/logs/learn2d-${t/:/-}-s20.txt 2>&1 ;;
    nbv2d-scorer-s20)  # learn2d-s20's scorer on the test split against session 16's 2D scorer, random, even and odd
      t=${TARGET2D:?}; n=${t/:/-}
      python3 -m nbv.run --data data/abc --checkpoint checkpoints/cpu2d.pt --split test --scorer results/learn2d-s20/$n.json \
        --policies candidate --inits 10 --budget 4 --out results/nbv2d-scorer-$n-s20 > results/logs/nbv2d-scorer-$n-s20.log 2>&1
      compare2d_candidate results/nbv2d-scorer-$n-s20 $n-s20
      for m in iou psnr; do
        python3 -m nbv.compare docs/results/nbv2d-scorer-both-s19 results/nbv2d-scorer-$n-s20 --policies candidate --metric $m \
          > results/logs/compare2d-scorer-$n-s20-vs-both-s19-$m.txt 2>&1
      done ;;
    replay2d-s21)  # the 420 committed 2D decisions (PSNR gains reused) replayed with the 22 features (session 21's
      # visibility features), exported next to the earlier files
      g="lambda_s=0.5,1;lambda_u=1,4,6;lambda_t=4;lambda_d=0.5,10;lam=0"; mkdir -p docs/results/decisions-s21
      for spec in abc-probe:40:tune2d-probe-psnr-s19 abc-fresh5:40:tune2d-fresh5-psnr-s20 abc-tune:60:tune2d-tune60-psnr-s20; do
        IFS=: read -r data n src <<< "$spec"
        python3 -m nbv.tune --data data/$data --checkpoint checkpoints/cpu2d.pt --split all --objects $n --budget 4 \
          --search "$g" --features --gains-from results/$src --out results/$src-s21 > results/logs/replay-$src-s21.log 2>&1 || continue
      done
      python3 -m nbv.learn --train results/tune2d-probe-psnr-s19-s21 --export docs/results/decisions-s21/tune2d-probe-psnr.npz
      python3 -m nbv.learn --train results/tune2d-fresh5-psnr-s20-s21 --export docs/results/decisions-s21/tune2d-fresh5-psnr.npz
      split_tune60 s21 ;;
    cv2d-s21)  # session 20's target on the 19 features of before and on all 22: held out on the pooled 300, and fitted
      # on those 300 and scored on the 120 tune40 decisions (the session-21 adoption rule)
      d=docs/results/decisions-s21; pool=$d/tune2d-probe-psnr.npz,$d/tune2d-fresh5-psnr.npz,$d/tune2d-tune20-psnr.npz
      python3 scripts/cv_targets.py $pool --targets both:2 --features $F19 --test $d/tune2d-tune40-psnr.npz > results/logs/cv2d-19-s21.txt 2>&1
      python3 scripts/cv_targets.py $pool --targets both:2 --test $d/tune2d-tune40-psnr.npz > results/logs/cv2d-22-s21.txt 2>&1 ;;
    learn2d-s21)  # the 22-feature both:2 scorer fitted on all 420 2D decisions (its log: every single feature's pick there too)
      d=docs/results/decisions-s21; mkdir -p results/learn2d-s21
      python3 -m nbv.learn --train $d/tune2d-probe-psnr.npz,$d/tune2d-fresh5-psnr.npz,$d/tune2d-tune20-psnr.npz,$d/tune2d-tune40-psnr.npz \
        --target both:2 --out results/learn2d-s21/both-2.json > results/logs/learn2d-both-2-s21.txt 2>&1 ;;
    nbv2d-scorer-s21)  # learn2d-s21's scorer on the test split against the shipped one (session 20's), random, even and odd
      nbv2d_scorer results/learn2d-s21/both-2.json s21 ;;
    tune3d-replay-s21)  # the 880 committed 3D decisions replayed (gains reused) with the 22 features, exported
      search="lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1"; mkdir -p docs/results/decisions-s21
      for set in probe:probe-s16:40:2 tune:features-s16:60:1 fresh5:fresh5-s17:40:2; do
        IFS=: read -r data from objects inits <<< "$set"
        python3 -m nbv.tune --data data/abc-$data --checkpoint checkpoints/cpu3d.pt --split all --objects $objects \
          --inits $inits --budget 5 --search "$search" --gains-from results/tune-$from-s18 --features \
          --out results/tune-$from-s21 > results/logs/tune-$from-s21.log 2>&1 || continue
        python3 -m nbv.learn --train results/tune-$from-s21 --export docs/results/decisions-s21/tune-$from.npz
      done ;;
    learn-features-s21)  # 3D: the 22 features against the 19 of before (z-scores, the shipped design), each set held out
      d=docs/results/decisions-s21; mkdir -p results/learn-features-s21
      for held in fresh5:fresh5-s17 tune60:features-s16 probe:probe-s16; do
        train=$(for s in probe-s16 features-s16 fresh5-s17; do [ $s != ${held##*:} ] && echo -n "$d/tune-$s.npz,"; done)
        python3 -m nbv.learn --train ${train%,} --test $d/tune-${held##*:}.npz --features $F19 \
          --out results/learn-features-s21/z19-to-${held%%:*}.json > results/logs/learn-features-z19-to-${held%%:*}-s21.txt 2>&1
        python3 -m nbv.learn --train ${train%,} --test $d/tune-${held##*:}.npz \
          --out results/learn-features-s21/z22-to-${held%%:*}.json > results/logs/learn-features-z22-to-${held%%:*}-s21.txt 2>&1
        python3 scripts/compare_scorers.py results/learn-features-s21/z19-to-${held%%:*}.json \
          results/learn-features-s21/z22-to-${held%%:*}.json $d/tune-${held##*:}.npz >> results/logs/compare-features-s21.txt 2>&1
      done ;;
    learn-z22-s21)  # the 22-feature 3D scorer fitted on all three sets
      d=docs/results/decisions-s21
      python3 -m nbv.learn --train $d/tune-probe-s16.npz,$d/tune-features-s16.npz,$d/tune-fresh5-s17.npz \
        --out results/learn-features-s21/view-scorer.json > results/logs/learn-z22-s21.txt 2>&1 ;;
    nbv3d-scorer-s21)  # it on the test split (candidate, 20 x 10) against session 14's episodes and the shipped scorer's run
      python3 -m nbv.run --preset tuned-3d --scorer results/learn-features-s21/view-scorer.json --policies candidate \
        --out results/nbv-scorer-s21 > results/logs/nbv-scorer-s21.log 2>&1
      for a in candidate random even odd oracle; do
        python3 -m nbv.compare docs/results/nbv-default-s14 results/nbv-scorer-s21 --policies candidate \
          --a-policy $a > results/logs/compare-scorer-s21-vs-$a.txt 2>&1
      done
      python3 -m nbv.compare docs/results/nbv-scorer-z19-s18 results/nbv-scorer-s21 --policies candidate \
        > results/logs/compare-scorer-s21-vs-z19-s18.txt 2>&1 ;;
    replay2d-s22)  # the 420 committed 2D decisions (gains reused) replayed with the 24 features (session 22's imagined
      # views), exported; the 22 features of session 21 checked equal to its files
      g="lambda_s=0.5,1;lambda_u=1,4,6;lambda_t=4;lambda_d=0.5,10;lam=0"; mkdir -p docs/results/decisions-s22
      for spec in abc-probe:40:tune2d-probe-psnr-s19-s21 abc-fresh5:40:tune2d-fresh5-psnr-s20-s21 abc-tune:60:tune2d-tune60-psnr-s20-s21; do
        IFS=: read -r data n src <<< "$spec"
        python3 -m nbv.tune --data data/$data --checkpoint checkpoints/cpu2d.pt --split all --objects $n --budget 4 \
          --search "$g" --features --gains-from results/$src --out results/${src%-s21}-s22 > results/logs/replay-${src%-s21}-s22.log 2>&1 || continue
      done
      python3 -m nbv.learn --train results/tune2d-probe-psnr-s19-s22 --export docs/results/decisions-s22/tune2d-probe-psnr.npz
      python3 -m nbv.learn --train results/tune2d-fresh5-psnr-s20-s22 --export docs/results/decisions-s22/tune2d-fresh5-psnr.npz
      split_tune60 s22
      python3 scripts/compare_decisions.py docs/results/decisions-s21 docs/results/decisions-s22 'tune2d-*.npz' > results/logs/replay2d-check-s22.txt 2>&1 ;;
    fidelity-s22)  # the built-in (cheap) imagined-view features against session 21's exact signal on the same 45 decisions
      python3 scripts/imagined_fidelity.py --exact docs/results/explore-s21/hallucination-probe-25-40.npz \
        --decisions docs/results/decisions-s22/tune2d-probe-psnr.npz > results/logs/imagined-fidelity-s22.txt 2>&1 ;;
    cv2d-s22)  # session 20's target on the 19 features and on the 19 + the 2 imagined: the session-22 adoption rule
      d=docs/results/decisions-s22; pool=$d/tune2d-probe-psnr.npz,$d/tune2d-fresh5-psnr.npz,$d/tune2d-tune20-psnr.npz
      python3 scripts/cv_targets.py $pool --targets both:2 --features $F19 --test $d/tune2d-tune40-psnr.npz > results/logs/cv2d-19-s22.txt 2>&1
      python3 scripts/cv_targets.py $pool --targets both:2 --features $F19,imagined_change,imagined_flips --test $d/tune2d-tune40-psnr.npz \
        > results/logs/cv2d-21-s22.txt 2>&1
      python3 scripts/cv_targets.py $pool --targets both:2 --test $d/tune2d-tune40-psnr.npz > results/logs/cv2d-24-s22.txt 2>&1 ;;
    learn2d-s22)  # the 21-feature both:2 scorer fitted on all 420 2D decisions
      d=docs/results/decisions-s22; mkdir -p results/learn2d-s22
      python3 -m nbv.learn --train $d/tune2d-probe-psnr.npz,$d/tune2d-fresh5-psnr.npz,$d/tune2d-tune20-psnr.npz,$d/tune2d-tune40-psnr.npz \
        --target both:2 --features $F19,imagined_change,imagined_flips --out results/learn2d-s22/both-2.json > results/logs/learn2d-both-2-s22.txt 2>&1 ;;
    nbv2d-scorer-s22)  # learn2d-s22's scorer on the test split against the shipped one (session 20's), random, even and odd
      nbv2d_scorer results/learn2d-s22/both-2.json s22 ;;
    cv2d-both-s22)  # the second session-22 rule: target both on the 21 features, held out
      d=docs/results/decisions-s22; pool=$d/tune2d-probe-psnr.npz,$d/tune2d-fresh5-psnr.npz,$d/tune2d-tune20-psnr.npz
      python3 scripts/cv_targets.py $pool --targets both --features $F19,imagined_change,imagined_flips --test $d/tune2d-tune40-psnr.npz \
        > results/logs/cv2d-21-both-s22.txt 2>&1 ;;
    learn2d-both-s22)  # the 21-feature both scorer fitted on all 420 2D decisions
      d=docs/results/decisions-s22; mkdir -p results/learn2d-s22
      python3 -m nbv.learn --train $d/tune2d-probe-psnr.npz,$d/tune2d-fresh5-psnr.npz,$d/tune2d-tune20-psnr.npz,$d/tune2d-tune40-psnr.npz \
        --target both --features $F19,imagined_change,imagined_flips --out results/learn2d-s22/both.json > results/logs/learn2d-both-s22.txt 2>&1 ;;
    nbv2d-scorer-both-s22)  # it on the test split against the shipped one (session 20's), random, even and odd
      nbv2d_scorer results/learn2d-s22/both.json both-s22
      for m in iou psnr; do
        python3 -m nbv.compare docs/results/nbv2d-scorer-s22 results/nbv2d-scorer-both-s22 --policies candidate --metric $m \
          > results/logs/compare2d-scorer-both-s22-vs-s22-$m.txt 2>&1
      done ;;
    nbv2d-fresh7-s23)  # the shipped 2D scorer, random, even, odd, then session 22's `both` scorer, on 20
      # parts no run had seen (a new build, seed 7), 10 inits, budget 4, the same seeds; compared episode by episode
      python3 -m render.build_abc --out data/abc-fresh7 --objects 20 --seed 7 --workers 1 > results/logs/build-fresh7-s23.log 2>&1
      fresh7_run candidate,random,even,odd checkpoints/view-scorer-2d.json results/nbv2d-fresh7-s23
      fresh7_run candidate docs/results/learn2d-s22/both.json results/nbv2d-fresh7-both-s23 ;;
    nbv2d-fresh7-both-2-s23)  # session 22's `both:2` scorer on the same episodes (for the record; not up for shipping)
      fresh7_run candidate docs/results/learn2d-s22/both-2.json results/nbv2d-fresh7-both-2-s23 ;;
    nbv2d-fresh8-s24)  # session 23's rule again on a third unseen set (seed 8): baselines and the shipped 2D scorer,
      # then `both`, then the rule's verdict
      python3 -m render.build_abc --out data/abc-fresh8 --objects 20 --seed 8 --workers 1 > results/logs/build-fresh8-s24.log 2>&1
      fresh8_run candidate,random,even,odd checkpoints/view-scorer-2d.json results/nbv2d-fresh8-s24
      fresh8_run candidate docs/results/learn2d-s22/both.json results/nbv2d-fresh8-both-s24
      python3 scripts/shipping_rule.py --new results/nbv2d-fresh8-both-s24 --baselines results/nbv2d-fresh8-s24 \
        --shipped results/nbv2d-fresh8-s24 > results/logs/shipping-rule-fresh8-s24.txt 2>&1 ;;
    pooled-both-s24)  # `both` against the shipped 2D scorer pooled over the test split and the two unseen sets (600
      # episodes; reported beside session 24's rule, not deciding); from the committed copies
      shipped_runs=docs/results/nbv2d-scorer-both-2-s20,docs/results/nbv2d-fresh7-s23,docs/results/nbv2d-fresh8-s24
      both_runs=docs/results/nbv2d-scorer-both-s22,docs/results/nbv2d-fresh7-both-s23,docs/results/nbv2d-fresh8-both-s24
      for m in iou psnr; do
        python3 -m nbv.compare $shipped_runs $both_runs --policies candidate --metric $m > results/logs/pooled-both-vs-shipped-$m-s24.txt 2>&1
        python3 -m nbv.compare docs/results/nbv2d-fresh7-s23,docs/results/nbv2d-fresh8-s24 \
          docs/results/nbv2d-fresh7-both-s23,docs/results/nbv2d-fresh8-both-s24 --policies candidate --metric $m \
          > results/logs/pooled-fresh-both-vs-shipped-$m-s24.txt 2>&1
      done ;;
    learn-pooled-s24)  # 3D: the listwise fit on the pooled scale against the per-decision one (19 features, z-scores),
      # each set held out, fitted on the other two (session 24's adoption rule)
      d=docs/results/decisions-s21; mkdir -p results/learn-pooled-s24
      for held in fresh5:fresh5-s17 tune60:features-s16 probe:probe-s16; do
        train=$(for s in probe-s16 features-s16 fresh5-s17; do [ $s != ${held##*:} ] && echo -n "$d/tune-$s.npz,"; done)
        for o in listwise listwise-pooled; do
          python3 -m nbv.learn --train ${train%,} --test $d/tune-${held##*:}.npz --features $F19 --objective $o \
            --out results/learn-pooled-s24/$o-to-${held%%:*}.json > results/logs/learn-$o-to-${held%%:*}-s24.txt 2>&1
        done
        python3 scripts/compare_scorers.py results/learn-pooled-s24/listwise-to-${held%%:*}.json \
          results/learn-pooled-s24/listwise-pooled-to-${held%%:*}.json $d/tune-${held##*:}.npz >> results/logs/compare-pooled-s24.txt 2>&1
      done
      python3 scripts/summarise_learn.py results/learn-pooled-s24/*.json > results/logs/summary-pooled-s24.txt 2>&1 ;;
    tune3d-fresh9-s24)  # a fourth set of 3D training decisions: 40 new parts (seed 9) x 2 inits, as tune3d-fresh5-s17
      python3 -m render.build_abc --out data/abc-fresh9 --objects 40 --seed 9 --workers 1 > results/logs/build-fresh9-s24.log 2>&1
      python3 -m nbv.tune --data data/abc-fresh9 --checkpoint checkpoints/cpu3d.pt --split all --objects 40 --inits 2 --budget 5 \
        --search "lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1" --features --out results/tune-fresh9-s24 \
        > results/logs/tune-fresh9-s24.log 2>&1
      mkdir -p docs/results/decisions-s24
      python3 -m nbv.learn --train results/tune-fresh9-s24 --export docs/results/decisions-s24/tune-fresh9-s24.npz \
        > results/logs/export-fresh9-s24.txt 2>&1 ;;
    learn-fresh9-s24)  # session 24's adoption rule: each earlier set held out, fitted on the other two plus fresh9; then all four
      d=docs/results/decisions-s21 n=docs/results/decisions-s24/tune-fresh9-s24.npz; mkdir -p results/learn-fresh9-s24
      for held in fresh5:fresh5-s17 tune60:features-s16 probe:probe-s16; do
        train=$(for s in probe-s16 features-s16 fresh5-s17; do [ $s != ${held##*:} ] && echo -n "$d/tune-$s.npz,"; done)
        python3 -m nbv.learn --train ${train}$n --test $d/tune-${held##*:}.npz --features $F19 \
          --out results/learn-fresh9-s24/plus9-to-${held%%:*}.json > results/logs/learn-plus9-to-${held%%:*}-s24.txt 2>&1
        python3 scripts/compare_scorers.py results/learn-pooled-s24/listwise-to-${held%%:*}.json \
          results/learn-fresh9-s24/plus9-to-${held%%:*}.json $d/tune-${held##*:}.npz >> results/logs/compare-plus9-s24.txt 2>&1
      done
      python3 scripts/summarise_learn.py results/learn-fresh9-s24/plus9-*.json > results/logs/summary-plus9-s24.txt 2>&1
      python3 -m nbv.learn --train $d/tune-probe-s16.npz,$d/tune-features-s16.npz,$d/tune-fresh5-s17.npz,$n --features $F19 \
        --out results/learn-fresh9-s24/view-scorer.json > results/logs/learn-four-sets-s24.txt 2>&1 ;;
    colour3d-s23)  # a colour head for the shipped 3D checkpoint, trained from renderings on its frozen occupancy
      python3 -m model.train --data data/abc --supervision 2d --colour-only --init checkpoints/cpu3d.pt --profile cpu \
        --lr 1e-3 --max-minutes 35 --val-every 250 --out runs/colour3d-s23 --no-progress > results/logs/colour3d-s23.log 2>&1 ;;
    imagined3d-model-s23)  # the 3D model's own imagined views (through that head) on the 320 committed probe decisions
      python3 scripts/explore_imagined_3d.py --imagine model --checkpoint runs/colour3d-s23/best.pt --episodes 80 \
        --out results/imagined3d-model-probe-0-80.npz > results/logs/imagined3d-model-s23.txt 2>&1 ;;
    recon-colour3d-s23)  # that head's PSNR on the test split (recon2d-full-s12's protocol; not the 2D setting: 3D-supervised occupancy)
      python3 -m eval.recon --data data/abc --checkpoint runs/colour3d-s23/best.pt --split test \
        --out results/recon-colour3d-s23 --mc-resolution 32 --meshes 2 > results/logs/recon-colour3d-s23.txt 2>&1 ;;
    gain-ceiling-s25)  # how much of the one-step gap a policy that does not see the capture can reach: 40 fresh9 episodes
      python3 scripts/explore_gain_ceiling.py --data data/abc-fresh9 --decisions results/tune-fresh9-s24 --episodes 40 \
        --jitter 5,15 --out results/gain-ceiling-fresh9-0-40.npz > results/logs/gain-ceiling-s25.txt 2>&1 ;;
    gain-ceiling-rep-s25)  # the same on the next 20 fresh9 episodes (10 other parts): does the refutation replicate?
      python3 scripts/explore_gain_ceiling.py --data data/abc-fresh9 --decisions results/tune-fresh9-s24 --skip 40 --episodes 20 \
        --jitter 5,15 --out results/gain-ceiling-fresh9-40-60.npz > results/logs/gain-ceiling-rep-s25.txt 2>&1 ;;
    nbv3d-full-s27)  # the whole default benchmark (all six policies, 20 x 10) with the shipped 3D scorer, timed on this machine
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --scorer checkpoints/view-scorer.json \
        --out results/nbv-full-s27 > results/logs/nbv-full-s27.log 2>&1
      python3 -m nbv.compare docs/results/nbv-default-s14 results/nbv-full-s27 > results/logs/compare-s14-s27.txt 2>&1
      python3 -m nbv.compare docs/results/nbv-scorer-occluded-s26 results/nbv-full-s27 --policies candidate \
        > results/logs/compare-s26-s27.txt 2>&1 ;;
    nbv3d-baselines-s27)  # random, even and odd on the whole test split on this machine (the scorer's run of session 26 pairs
      # with them without crossing machines), then candidate (session 26's scorer run) against each
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --policies random,even,odd \
        --out results/nbv-baselines-s27 > results/logs/nbv-baselines-s27.log 2>&1
      for a in random even odd; do
        python3 -m nbv.compare results/nbv-baselines-s27 docs/results/nbv-scorer-occluded-s26 --policies candidate --a-policy $a \
          > results/logs/compare-scorer-s26-vs-$a-s27.txt 2>&1
        python3 -m nbv.compare docs/results/nbv-default-s14 results/nbv-baselines-s27 --policies $a \
          > results/logs/compare-$a-xeon-s14-vs-epyc-s27.txt 2>&1
      done ;;
    nbv3d-gradient-s27)  # the gradient policy on the whole test split on this machine: do its means pair with the Xeon's?
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --policies gradient \
        --out results/nbv-gradient-s27 > results/logs/nbv-gradient-s27.log 2>&1
      python3 -m nbv.compare docs/results/nbv-default-s14 results/nbv-gradient-s27 --policies gradient \
        > results/logs/compare-gradient-xeon-s14-vs-epyc-s27-all.txt 2>&1
      python3 -m nbv.compare results/nbv-baselines-s27 results/nbv-gradient-s27 --policies gradient --a-policy random \
        > results/logs/compare-gradient-vs-random-s27.txt 2>&1 ;;
    tune-speed-s28)  # nbv.tune's uncertainties three ways (nbv.bench_tune), and the default search on 2 objects before / after
      python3 -m nbv.bench_tune > results/logs/bench-tune-s28.txt 2>&1
      rm -rf /tmp/wt-s27 results/tune-speed-before-s28 results/tune-speed-after-s28
      git worktree add -f /tmp/wt-s27 81a0725 > /dev/null && ln -sfn "$PWD/data" /tmp/wt-s27/data
      (cd /tmp/wt-s27 && PYTHONPATH=/tmp/wt-s27 /usr/bin/time -f "wall %e s, user %U s, sys %S s" python3 -m nbv.tune --objects 2 \
        --out "$OLDPWD/results/tune-speed-before-s28") > results/logs/tune-speed-before-s28.log 2>&1
      /usr/bin/time -f "wall %e s, user %U s, sys %S s" python3 -m nbv.tune --objects 2 --out results/tune-speed-after-s28 \
        > results/logs/tune-speed-after-s28.log 2>&1
      cmp results/tune-speed-before-s28/tune.json results/tune-speed-after-s28/tune.json >> results/logs/tune-speed-after-s28.log 2>&1 \
        && echo "tune.json: identical" >> results/logs/tune-speed-after-s28.log
      git worktree remove --force /tmp/wt-s27 ;;
    nbv3d-full-s29)  # the whole default benchmark (tuned preset, as session 14's) timed on this machine, then against session 14's Xeon run
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --out results/nbv-default-s29 \
        > results/logs/nbv-default-s29.log 2>&1
      python3 -m nbv.compare docs/results/nbv-default-s14 results/nbv-default-s29 > results/logs/compare-s14-s29.txt 2>&1 ;;
    bench-oracle-spp-s30)  # the oracle's band screen given captures of fewer samples per pixel (20 decisions)
      python3 -m nbv.bench_oracle --episodes 5 --screens 2000 --finalists 1,2,3,4 --bands 0.3 --screen-spp 8,4,2 \
        > results/logs/bench-oracle-spp-s30.txt 2>&1 ;;
    nbv3d-full-s30)  # the whole default benchmark timed again on this session's EPYC, then against session 29's run
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --out results/nbv-default-s30 \
        > results/logs/nbv-default-s30.log 2>&1
      python3 -m nbv.compare docs/results/nbv-default-s29 results/nbv-default-s30 > results/logs/compare-s29-s30.txt 2>&1 ;;
    nbv3d-full-s34)  # the whole default benchmark on session 34's EPYC with sessions 31-34's code, then against session 30's run
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --out results/nbv-default-s34 \
        > results/logs/nbv-default-s34.log 2>&1
      python3 -m nbv.compare docs/results/nbv-default-s29 results/nbv-default-s34 > results/logs/compare-s29-s34.txt 2>&1 ;;   # (s30 keeps no episodes.csv: its rows are s29s)
    nbv-visible-entropy-s35)  # examples/policies.py's visible_entropy (classical occlusion-aware information gain) on the test
      # split, paired with session 29's random and candidate (tuned-3d) rows: same first views and capture seeds
      example_policy_vs_s29 visible_entropy nbv-visible-entropy-s35 ;;
    nbv-coverage-gain-s36)  # examples/policies.py's coverage_gain (surface no acquired view sees, as coverage planners score
      # views) on the test split, paired with session 29's random, candidate (tuned-3d), even and odd rows
      example_policy_vs_s29 coverage_gain nbv-coverage-gain-s36 ;;
    nbv-max-entropy-s36)  # examples/policies.py's max_entropy (the mean occupancy entropy along the view's rays: the paper's
      # uncertainty without its silhouette and depth terms) on the test split, against session 29's rows
      example_policy_vs_s29 max_entropy nbv-max-entropy-s36 ;;
    nbv-opposite-s36)  # examples/policies.py's opposite (the pool's view most opposite the acquired views' mean direction,
      # ignoring the reconstruction) on the test split, against session 29's rows
      example_policy_vs_s29 opposite nbv-opposite-s36 ;;
    leaderboard-s36)  # every policy measured on the default test split with the shipped checkpoint, one ranked table
      python3 -m nbv.leaderboard docs/results/nbv-default-s29 docs/results/nbv-scorer-var-along-s33:candidate=candidate+scorer \
        docs/results/nbv-visible-entropy-s35 docs/results/nbv-coverage-gain-s36 docs/results/nbv-max-entropy-s36 \
        docs/results/nbv-opposite-s36 --out docs/results/leaderboard-s36 \
        > results/logs/leaderboard-s36.txt 2>&1 ;;
    leaderboard2d-s36)  # the 2D checkpoint's policies on the test split (sessions 15, 16 and the shipped 2D scorer, session 22's both.json), by PSNR and IoU
      for m in psnr iou; do
        python3 -m nbv.leaderboard docs/results/nbv2d-20x10-s15 docs/results/nbv2d-even-odd-s16 \
          docs/results/nbv2d-scorer-both-s22:candidate=candidate+scorer --metric $m --out docs/results/leaderboard2d-$m-s36 \
          > results/logs/leaderboard2d-$m-s36.txt 2>&1
      done ;;
    nbv-hull-s35)  # the visual hull instead of the network (--field visual-hull): five policies on the test split, then the
      # network's run of the same seeds (session 29: random, even and odd acquire the very same views) against it
      python3 -m nbv.run --field visual-hull --policies candidate,random,even,odd,oracle --out results/nbv-hull-s35 \
        > results/logs/nbv-hull-s35.log 2>&1
      for p in random even odd; do
        python3 -m nbv.compare docs/results/nbv-default-s29 results/nbv-hull-s35 --policies $p \
          > results/logs/compare-network-s29-vs-hull-$p.txt 2>&1
      done ;;
    nbv3d-full-s31)  # the whole default benchmark with the 16^3 band grid (session 31), then against session 30's run
      /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.run --preset tuned-3d --band-grid 16 --out results/nbv-default-s31 \
        > results/logs/nbv-default-s31.log 2>&1
      python3 -m nbv.compare results/nbv-default-s30 results/nbv-default-s31 > results/logs/compare-s30-s31.txt 2>&1
      python3 docs/results/speed-s31/instance_control.py results/logs/nbv-default-s30.log results/nbv-default-s30/episodes.csv \
        results/logs/nbv-default-s31.log results/nbv-default-s31/episodes.csv > results/logs/instance-control-s30-s31.txt 2>&1
      python3 docs/results/speed-s31/exact_check.py results/nbv-default-s30 results/nbv-default-s31 --rows 6 \
        > results/logs/exact-check-s30-s31.txt 2>&1 ;;
    bench-iou-20objects-s31)  # the banded IoU on every test object (dataset views K = 1..5), 16^3 and 32^3 band grids
      for g in 16 32; do
        python3 -m nbv.bench_iou --episodes 20 --grid $g --margins 0.3 > docs/results/speed-s31/bench-iou-20objects-grid$g.txt 2>&1
      done ;;
    bench-oracle-band-s31)  # the oracle's band screen on the 16^3 band grid and on the 32^3 decision grid
      for g in 16 32; do
        /usr/bin/time -f "wall %e s, max RSS %M KiB" python3 -m nbv.bench_oracle --episodes 5 --screens 2000 \
          --finalists 1,2,3 --bands 0.2,0.3,0.4 --screen-spp 0 --band-grid $g > results/logs/bench-oracle-band$g-s31.txt 2>&1
      done ;;
    shape-axes-s33)  # the principal-axis descriptors of the truth (H6), of the reconstruction replayed (H7), the
      # four decision sets with pred_var_along, and the held-out refit on the shipped 20 features
      python3 scripts/explore_shape_axes.py --out results/shape-axes-s33.json > results/logs/shape-axes-truth-s33.txt 2>&1
      python3 scripts/explore_shape_axes.py --predicted --out results/shape-axes-pred-s33.npz > results/logs/shape-axes-pred-s33.txt 2>&1
      S26=docs/results/decisions-s26
      python3 scripts/explore_shape_axes.py --features results/shape-axes-pred-s33.npz --out results/decisions-s33 \
        --add-to $S26/tune-probe-s16-occluded.npz,$S26/tune-features-s16-occluded.npz,$S26/tune-fresh5-s17-occluded.npz,$S26/tune-fresh9-s24-occluded.npz
      python3 scripts/explore_hidden_scorer.py --hidden results/shape-axes-pred-s33.npz --feature pred_var_along --base 20 \
        > results/logs/heldout-var-along-s33.txt 2>&1 ;;
    nbv3d-scorer-var-along-s33)  # the 21-feature scorer fitted on the four sets, then candidate on the test split
      D=docs/results/decisions-s33
      python3 -m nbv.learn --train $D/tune-probe-s16-occluded-var-along.npz,$D/tune-features-s16-occluded-var-along.npz,$D/tune-fresh5-s17-occluded-var-along.npz,$D/tune-fresh9-s24-occluded-var-along.npz \
        --features $F19,pred_occluded,pred_var_along --out results/learn-var-along-s33/view-scorer.json > results/logs/learn-var-along-s33.txt 2>&1
      python3 -m nbv.run --preset tuned-3d --scorer results/learn-var-along-s33/view-scorer.json --policies candidate \
        --out results/nbv-scorer-var-along-s33 > results/logs/nbv-scorer-var-along-s33.log 2>&1
      python3 -m nbv.compare docs/results/nbv-scorer-occluded-s26 results/nbv-scorer-var-along-s33 --policies candidate \
        > results/logs/compare-var-along-vs-s26-scorer.txt 2>&1
      for a in random even odd; do
        python3 -m nbv.compare docs/results/nbv-baselines-s27 results/nbv-scorer-var-along-s33 --policies candidate --a-policy $a \
          > results/logs/compare-var-along-vs-$a.txt 2>&1
      done ;;
    psnr-split-s19)  # where the shipped 2D checkpoint's PSNR error lies (6 test objects x 3 targets, K = 5)
      python3 scripts/psnr_error_split.py --data data/abc --checkpoint checkpoints/cpu2d.pt --split test --objects 6 \
        > results/logs/psnr-split-s19.txt 2>&1 ;;
    *) echo "unknown step $s" >&2; exit 2 ;;
  esac
  echo "$s done ($(date +%T))"
done
