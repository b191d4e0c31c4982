#!/usr/bin/env bash
# Round 11's kpn_t: 1600 more steps of round 10's recipe (finetune_round10.sh) from the shipped
# weights, beside the lean layer 2's run (train_lean_round11.sh), so that the two restorers
# compared in round 11 have both trained further. One core, about 2.2 s a step; resumable.
cd "$(dirname "$0")/../.."
set -f  # 3*scenes+deadleaves: no globbing
OMP_NUM_THREADS=1 python examples/train_restorer.py --out runs/r11_kpn_t --model kpn_t \
    --init pretrained:kpn_t --crop 160x512 --batch 4 --lr 1e-4 --rain opaque \
    --data 3*scenes+deadleaves --clean-fraction 0.5 --color-jitter 0.8 --jitter-kept-only \
    --scene-exposure 1 1 --steps 1600 --eval-every 400 --ckpt-every 100 --keep 20 --resume auto
