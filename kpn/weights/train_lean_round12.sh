#!/usr/bin/env bash
# Round 12: two continuations of round 11's lean layer 2 (its candidate card), 2000 more
# layer-2-only steps each at a third of round 11's learning rate (its PSNR swung by 2 dB at
# 3e-4), layer 1 and the gate frozen as shipped. Run "gt" learns from the truth alone, as round
# 11 did; run "distil" also learns the shipped plain layer 2's output (--teacher, weight 1),
# a target a smaller layer 2 can reach. One core each, resumable; round 10's data and rain.
# Measured on the 8 held-out 188x621 scenes (round 11's candidate: 23.80 dB), then stopped for
# train_lean_round12b.sh (varied exposure) and finetune_round12.sh: "gt" 23.50 at step 500;
# "distil" 23.92 / 24.17 / 24.11 at steps 500 / 1000 / 1400.
cd "$(dirname "$0")/../.."
set -f  # 3*scenes+deadleaves: no globbing
common="--model dlkpn_t --init kpn/weights/candidates/round11_lean/dlkpn_t.json
    --train-only layer2 --stage-targets
    --model-kwargs {\"gate\":true,\"gate_pool\":\"max\",\"lean\":true}
    --crop 160x512 --batch 4 --lr 1e-4 --rain opaque --data 3*scenes+deadleaves
    --clean-fraction 0.5 --color-jitter 0.8 --jitter-kept-only --scene-exposure 1 1
    --steps 2000 --eval-every 500 --ckpt-every 100 --keep 20 --resume auto"
train() { OMP_NUM_THREADS=1 python examples/train_restorer.py $common "$@"; }
mkdir -p runs
train --out runs/r12_lean_gt > runs/r12_lean_gt.txt 2>&1 &
train --out runs/r12_lean_distil --teacher pretrained:dlkpn_t --teacher-weight 1 \
    > runs/r12_lean_distil.txt 2>&1 &
wait
