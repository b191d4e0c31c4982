#!/usr/bin/env bash
# Round 3 of the shipped dlkpn_t: 1400 more steps from round 2 (finetune_shipped.sh's step 1200)
# on still larger crops (160x512) with more clean images (30 %: clean input must be left alone),
# lr 1.5e-4 cosine, same data and rain. One core, about 80 minutes on the 2-core CPU.
# kpn_t got the same round later, first thing in finetune_round4.sh (equal steps for both).
cd "$(dirname "$0")/../.."
OMP_NUM_THREADS=1 nohup python examples/train_restorer.py --out runs/r3_dlkpn_t --model dlkpn_t \
    --stage-targets --init runs/ft_dlkpn_t/checkpoints/ckpt_00001200.pt --crop 160x512 \
    --batch 4 --lr 1.5e-4 --steps 1400 --rain mixed --data "3*scenes+deadleaves" \
    --clean-fraction 0.3 --eval-every 200 --ckpt-every 100 --keep 20 --resume auto \
    > runs/r3_dlkpn_t.txt 2>&1 &
