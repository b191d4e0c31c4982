#!/usr/bin/env bash
# Round 2 of the rain gate: 600 more gate-only steps from train_gate.sh's step 1600 on the
# "streaky" mixture ("wide" plus a third of the images with streaks on a clear frame), since the
# first gate took fog for rain and sharp streaks without fog for clean. The restorer is still
# the shipped dlkpn_t, untouched.
set -euo pipefail
cd "$(dirname "$0")/../.."
python examples/train_restorer.py --model dlkpn_t \
    --init runs/gate_dlkpn_t/checkpoints/ckpt_00001600.pt \
    --model-kwargs '{"gate": true}' --gate-only --gate-weight 1 \
    --data '3*scenes+deadleaves' --rain streaky --crop 160x512 --batch 8 --steps 600 \
    --lr 3e-4 --color-jitter 0.8 --clean-fraction 0.5 \
    --eval-every 200 --ckpt-every 100 --keep 20 --out runs/gate2_dlkpn_t --resume auto "$@"
