#!/usr/bin/env bash
# Round 6 of both shipped restorers: 800 steps of round 4's recipe (160x512 crops, mixed rain,
# 30 % clean, colour jitter 0.8) from the shipped 5400-step weights, with the darkening made
# identifiable: every scene at camera exposure 1 (--scene-exposure 1 1) and the colour jitter
# applied only to the images left clean (--jitter-kept-only). A darker rainy frame is then
# always the rain's darkening, and clean input of any colour still learns to pass unchanged.
# One core each, about an hour on the 2-core CPU; resumable (--resume auto).
cd "$(dirname "$0")/../.."
set -f  # $common holds 3*scenes+deadleaves: no globbing
common="--crop 160x512 --batch 4 --lr 1e-4 --rain mixed --data 3*scenes+deadleaves
    --clean-fraction 0.3 --color-jitter 0.8 --jitter-kept-only --scene-exposure 1 1
    --steps 800 --eval-every 200 --ckpt-every 100 --keep 20 --resume auto"
train() { OMP_NUM_THREADS=1 python examples/train_restorer.py $common "$@"; }
train --out runs/r6_dlkpn_t --model dlkpn_t --stage-targets --init pretrained:dlkpn_t \
    > runs/r6_dlkpn_t.txt 2>&1 &
train --out runs/r6_kpn_t --model kpn_t --init pretrained:kpn_t > runs/r6_kpn_t.txt 2>&1 &
wait
