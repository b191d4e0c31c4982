#!/usr/bin/env bash
# Round 11's rain gate: the shipped gate fine-tuned alone (--gate-only; layer 1 and the restorer
# untouched) on the "drops" mixture ("opaque" plus solid drops on a clear frame, no fog and no
# dimming), 600 steps at lr 5e-4, max pooling. Measured, not shipped (README, round 11): it opened
# a little wider on kornia's drops and less on RCFLane's rain. One core, 3-4 s a step (about 35 min);
# resumable. Evaluated by kpn/weights/evaluate_round.sh round11_gate CKPT.
set -euo pipefail
cd "$(dirname "$0")/../.."
OMP_NUM_THREADS=1 python examples/train_restorer.py --model dlkpn_t --init pretrained:dlkpn_t \
    --model-kwargs '{"gate": true, "gate_pool": "max"}' --gate-only --gate-weight 1 \
    --data '3*scenes+deadleaves' --rain drops --crop 160x512 --batch 8 --steps 600 \
    --lr 5e-4 --color-jitter 0.8 --clean-fraction 0.5 \
    --eval-every 200 --ckpt-every 100 --keep 20 --out runs/gate11_dlkpn_t --resume auto "$@"
