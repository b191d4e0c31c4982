#!/usr/bin/env bash
# Round 13's rain gate: the shipped gate fine-tuned alone (train_gate.sh: --gate-only, restorer
# untouched) on the "sparse" mixture ("drops" plus sparse short near-vertical drops on a clear
# frame, the shower kornia's RandomRain draws), round 11's schedule: 600 steps at lr 5e-4, max
# pooling. The shipped gate scores such rain 0.00-0.39 even on our own scenes. Both cores,
# about 18 min; resumable. Evaluated by kpn/weights/evaluate_round.sh round13_gate CKPT.
set -euo pipefail
cd "$(dirname "$0")/../.."
bash kpn/weights/train_gate.sh --model-kwargs '{"gate": true, "gate_pool": "max"}' \
    --rain sparse --steps 600 --lr 5e-4 --out runs/gate13_dlkpn_t "$@"
