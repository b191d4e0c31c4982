#!/usr/bin/env bash
# Round 5's two controls for dlkpn_t, each 600 steps from the same 5400-step weights as
# finetune_round5.sh and otherwise its recipe:
#   runs/r5c_dlkpn_t  --streak-weight 0       (is the streak weight what helps?)
#   runs/r5w_dlkpn_t  --rain wide             (does the thin-streak, darkened component help?)
# One core each, about 45 minutes on the 2-core CPU.
cd "$(dirname "$0")/../.."
set -f  # $common holds 3*scenes+deadleaves: no globbing
common="--model dlkpn_t --stage-targets --crop 160x512 --batch 4 --lr 1e-4
    --data 3*scenes+deadleaves --clean-fraction 0.3 --color-jitter 0.8 --steps 600
    --eval-every 200 --ckpt-every 100 --keep 20 --resume auto
    --init runs/r4_dlkpn_t/checkpoints/ckpt_00000800.pt"
train() { OMP_NUM_THREADS=1 python examples/train_restorer.py $common "$@"; }
[ "${1:-both}" != wide ] && train --out runs/r5c_dlkpn_t --rain mixed --streak-weight 0 \
    > runs/r5c_dlkpn_t.txt 2>&1 &
[ "${1:-both}" != control ] && train --out runs/r5w_dlkpn_t --rain wide --streak-weight 4 \
    > runs/r5w_dlkpn_t.txt 2>&1 &
wait
