#!/usr/bin/env bash
# Fit DLKPN's rain gate to the shipped dlkpn_t weights (which stay as they are: --gate-only).
# The gate learns "was this image rained?" (binary cross-entropy, --gate-weight) and, through
# the blend x + p (restored - x), where the restoration helps. Clean images are colour-jittered
# like the rained ones, so that colour is no cue; half of them stay clean.
set -euo pipefail
cd "$(dirname "$0")/../.."
python examples/train_restorer.py --model dlkpn_t --init pretrained:dlkpn_t \
    --model-kwargs '{"gate": true}' --gate-only --gate-weight 1 \
    --data '3*scenes+deadleaves' --rain wide --crop 160x512 --batch 8 --steps 1600 \
    --lr 1e-3 --color-jitter 0.8 --clean-fraction 0.5 \
    --eval-every 200 --ckpt-every 100 --keep 20 --out runs/gate_dlkpn_t --resume auto "$@"
