#!/usr/bin/env bash
# Refit round 10's rain gate (finetune_round10.sh trained it alongside the restorer at lr 1e-4,
# which left it half shut on rain: p ~ 0.49 on the trainer's held-out rainy images) on its own
# (--gate-only, restorer untouched): train_gate_round7.sh's recipe, max pooling, on the
# "opaque" mixture, so solid 1-px drops on a clear frame count as rain.
# Usage: kpn/weights/train_gate_round10.sh [train_restorer.py options]
set -euo pipefail
cd "$(dirname "$0")/../.."
python examples/train_restorer.py --model dlkpn_t \
    --init runs/r10_dlkpn_t/checkpoints/ckpt_00000600.pt \
    --model-kwargs '{"gate": true, "gate_pool": "max"}' --gate-only --gate-weight 1 \
    --data '3*scenes+deadleaves' --rain opaque --crop 160x512 --batch 8 --steps 1000 \
    --lr 1e-3 --color-jitter 0.8 --clean-fraction 0.5 \
    --eval-every 200 --ckpt-every 100 --keep 20 --out runs/gate10_dlkpn_t --resume auto "$@"
