#!/usr/bin/env bash
# Round 5 of both shipped restorers: 600 steps of round 4's recipe (160x512 crops, mixed rain,
# 30 % clean, colour jitter 0.8) with streak pixels weighted in the final stage's L1
# (--streak-weight 4: each pixel counts 1 + 4 R, R RCFLane's streak matte), from the 5400-step
# weights (runs/r4_*, step 800). One core each, about 45 minutes on the 2-core CPU.
cd "$(dirname "$0")/../.."
set -f  # $common holds 3*scenes+deadleaves: no globbing
common="--crop 160x512 --batch 4 --lr 1e-4 --rain mixed --data 3*scenes+deadleaves
    --clean-fraction 0.3 --color-jitter 0.8 --streak-weight 4 --steps 600
    --eval-every 200 --ckpt-every 100 --keep 20 --resume auto"
train() { OMP_NUM_THREADS=1 python examples/train_restorer.py $common "$@"; }
train --out runs/r5_dlkpn_t --model dlkpn_t --stage-targets \
    --init runs/r4_dlkpn_t/checkpoints/ckpt_00000800.pt > runs/r5_dlkpn_t.txt 2>&1 &
train --out runs/r5_kpn_t --model kpn_t \
    --init runs/r4_kpn_t/checkpoints/ckpt_00000800.pt > runs/r5_kpn_t.txt 2>&1 &
wait
