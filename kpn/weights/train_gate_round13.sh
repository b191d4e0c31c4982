#!/usr/bin/env bash
# Round 13's rain gate: the shipped gate fine-tuned alone (--gate-only; restorer untouched) on
# the "sparse" mixture ("drops" plus sparse short near-vertical drops on a clear frame, the
# shower kornia's RandomRain draws), round 11's recipe: 600 steps at lr 5e-4, max pooling. The
# shipped gate scores such rain 0.00-0.39 even on our own scenes. Both cores; resumable.
# Evaluated by kpn/weights/evaluate_round.sh round13_gate CKPT.
set -euo pipefail
cd "$(dirname "$0")/../.."
python examples/train_restorer.py --model dlkpn_t --init pretrained:dlkpn_t \
    --model-kwargs '{"gate": true, "gate_pool": "max"}' --gate-only --gate-weight 1 \
    --data '3*scenes+deadleaves' --rain sparse --crop 160x512 --batch 8 --steps 600 \
    --lr 5e-4 --color-jitter 0.8 --clean-fraction 0.5 \
    --eval-every 200 --ckpt-every 100 --keep 20 --out runs/gate13_dlkpn_t --resume auto "$@"
