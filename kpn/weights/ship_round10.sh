#!/usr/bin/env bash
# Ship round 10: kpn_t = finetune_round10.sh's step 600, dlkpn_t = its step 600 with the gate
# refitted by train_gate_round10.sh (step 1000); then the adaptive threshold and every README
# figure (ship_gate.sh).
# Usage: kpn/weights/ship_round10.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
python -m kpn.pretrained runs/r10_kpn_t/checkpoints/ckpt_00000600.pt kpn_t
bash kpn/weights/ship_gate.sh runs/gate10_dlkpn_t/checkpoints/ckpt_00001000.pt
