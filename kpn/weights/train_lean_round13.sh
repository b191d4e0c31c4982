#!/usr/bin/env bash
# Round 13: the round-12 lean candidate (round 11's lean layer 2 plus 1500 distilled steps at
# varied exposure) trained on with the same recipe, because it was still rising (24.23 / 24.26 /
# 24.30 dB on the 8 held-out scenes at 500 / 1000 / 1500). 1500 more layer-2-only steps, lr 1e-4,
# teacher weight 1; one core, about 2.9 s a step; resumable.
cd "$(dirname "$0")/../.."
set -f  # 3*scenes+deadleaves: no globbing
OMP_NUM_THREADS=1 python examples/train_restorer.py --out runs/r13_lean_distil --model dlkpn_t \
    --init kpn/weights/candidates/round12_lean/dlkpn_t.json --train-only layer2 --stage-targets \
    --model-kwargs '{"gate": true, "gate_pool": "max", "lean": true}' \
    --teacher pretrained:dlkpn_t --teacher-weight 1 \
    --crop 160x512 --batch 4 --lr 1e-4 --rain opaque --data 3*scenes+deadleaves \
    --clean-fraction 0.5 --color-jitter 0.8 --jitter-kept-only \
    --steps 1500 --eval-every 500 --ckpt-every 100 --keep 20 --resume auto
