#!/usr/bin/env bash
# Round 12's lean candidate: a lean layer-2 checkpoint (train_lean_round12b.sh) as a weight card
# with its adaptive threshold calibrated, in kpn/weights/candidates/round12_lean.
# Usage: kpn/weights/ship_round12.sh [CHECKPOINT]
set -euo pipefail
cd "$(dirname "$0")/../.."
bash kpn/weights/ship_candidate.sh "${1:-runs/r12b_lean_distil/checkpoints/ckpt_00001500.pt}" \
    kpn/weights/candidates/round12_lean
