#!/usr/bin/env bash
# Round 4 of both shipped restorers, so that they end with equal steps on equal data:
#  1. kpn_t catches up on round 3's recipe (finetune_round3.sh: 1400 steps at 160x512, clean 30 %)
#     from its 3200-step weights (runs/ft_kpn_t step 1200);
#  2. both then train 800 steps with the clean images colour-jittered (--color-jitter 0.8: real
#     photos are warmer, flatter, greyer than the scenes; without it layer 1 "dehazes" clean
#     photos), dlkpn_t from round 3 (4600 steps), kpn_t from step 1 (4600 steps).
# One core each, about 50 (dlkpn_t) and 110 (kpn_t) minutes on the 2-core CPU.
cd "$(dirname "$0")/../.."
set -f  # $common holds 3*scenes+deadleaves: no globbing
common="--crop 160x512 --batch 4 --lr 1.5e-4 --rain mixed --data 3*scenes+deadleaves
    --clean-fraction 0.3 --eval-every 200 --ckpt-every 100 --keep 20 --resume auto"
train() { OMP_NUM_THREADS=1 python examples/train_restorer.py $common "$@"; }
train --out runs/r4_dlkpn_t --model dlkpn_t --stage-targets --color-jitter 0.8 --steps 800 \
    --init runs/r3_dlkpn_t/checkpoints/ckpt_00001400.pt > runs/r4_dlkpn_t.txt 2>&1 &
(
    train --out runs/r3_kpn_t --model kpn_t --steps 1400 \
        --init runs/ft_kpn_t/checkpoints/ckpt_00001200.pt > runs/r3_kpn_t.txt 2>&1
    train --out runs/r4_kpn_t --model kpn_t --color-jitter 0.8 --steps 800 \
        --init runs/r3_kpn_t/checkpoints/ckpt_00001400.pt > runs/r4_kpn_t.txt 2>&1
) &
wait
