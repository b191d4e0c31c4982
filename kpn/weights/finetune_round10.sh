#!/usr/bin/env bash
# Round 10 of both shipped restorers: 600 more steps of round 7's recipe (finetune_round7.sh)
# from the shipped weights, on the "opaque" rain mixture ("wide" plus solid 1-px drops, the kind
# kornia's and albumentations' generators draw and no earlier round showed the restorers).
# dlkpn_t keeps its max-pooled gate and trains it with the restorer (--gate-weight 1; at this
# lr it stayed half shut, hence train_gate_round10.sh). One core each, 22 (kpn_t) and 31
# (dlkpn_t) minutes on the 2-core CPU; resumable.
cd "$(dirname "$0")/../.."
set -f  # $common holds 3*scenes+deadleaves: no globbing
common="--crop 160x512 --batch 4 --lr 1e-4 --rain opaque --data 3*scenes+deadleaves
    --clean-fraction 0.5 --color-jitter 0.8 --jitter-kept-only --scene-exposure 1 1
    --steps 600 --eval-every 200 --ckpt-every 100 --keep 20 --resume auto"
train() { OMP_NUM_THREADS=1 python examples/train_restorer.py $common "$@"; }
train --out runs/r10_dlkpn_t --model dlkpn_t --stage-targets --init pretrained:dlkpn_t \
    --model-kwargs '{"gate": true, "gate_pool": "max"}' --gate-weight 1 \
    > runs/r10_dlkpn_t.txt 2>&1 &
train --out runs/r10_kpn_t --model kpn_t --init pretrained:kpn_t > runs/r10_kpn_t.txt 2>&1 &
wait
