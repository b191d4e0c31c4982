#!/usr/bin/env bash
# Ship round 7: kpn_t = the round-7 candidate (kpn/weights/candidates/round7, kept there: it is
# where train_gate_round7.sh starts), dlkpn_t = that candidate's dlkpn_t plus the rain gate that
# train_gate_round7.sh fitted (CKPT); then every README figure (ship_gate.sh).
# Usage: kpn/weights/ship_round7.sh runs/gate7_max_dlkpn_t/checkpoints/ckpt_00001000.pt
set -euo pipefail
cd "$(dirname "$0")/../.."
cp kpn/weights/candidates/round7/kpn_t.pt kpn/weights/candidates/round7/kpn_t.json kpn/weights/
bash kpn/weights/ship_gate.sh "$1"
