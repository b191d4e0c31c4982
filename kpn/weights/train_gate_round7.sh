#!/usr/bin/env bash
# Fit a rain gate to the round-7 candidate dlkpn_t (kpn/weights/candidates/round7), which stays
# as it is (--gate-only): train_gate.sh's recipe for 1000 steps (its gate had settled by then),
# with the gate's pooling over the image given as POOL (mean or max).
# Usage: kpn/weights/train_gate_round7.sh POOL [train_restorer.py options]
set -euo pipefail
cd "$(dirname "$0")/../.."
pool=$1
shift
python examples/train_restorer.py --model dlkpn_t --init kpn/weights/candidates/round7/dlkpn_t.json \
    --model-kwargs "{\"gate\": true, \"gate_pool\": \"$pool\"}" --gate-only --gate-weight 1 \
    --data '3*scenes+deadleaves' --rain wide --crop 160x512 --batch 8 --steps 1000 \
    --lr 1e-3 --color-jitter 0.8 --clean-fraction 0.5 \
    --eval-every 200 --ckpt-every 100 --keep 20 --out "runs/gate7_${pool}_dlkpn_t" --resume auto "$@"
