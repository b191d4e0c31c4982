#!/usr/bin/env bash
# Round 13: the round-12 lean candidate (round 11's lean layer 2 plus 1500 distilled steps at
# varied exposure) trained on with round 12b's recipe, because it was still rising (24.23 /
# 24.26 / 24.30 dB on the 8 held-out scenes at 500 / 1000 / 1500). 1500 more layer-2-only steps,
# lr 1e-4, teacher weight 1; one core, about 2.4 s a step; resumable.
cd "$(dirname "$0")/../.."
bash kpn/weights/train_lean_round12b.sh --init kpn/weights/candidates/round12_lean/dlkpn_t.json \
    --out runs/r13_lean_distil "$@"
