#!/usr/bin/env bash
# Ship a gate run's checkpoint (train_gate.sh: the shipped dlkpn_t plus its rain gate) as
# dlkpn_t, calibrate the adaptive threshold (now on the gate's probability), and remake every
# README figure of the shipped weights.
# Usage: kpn/weights/ship_gate.sh runs/gate_dlkpn_t/checkpoints/ckpt_00001600.pt
set -euo pipefail
cd "$(dirname "$0")/../.."
ckpt=$1
# Calibrated on the checkpoint itself, so the card is written once: a run started from
# pretrained:dlkpn_t reads its steps from the card being replaced, and a second export would
# count its own steps twice.
threshold=$(python - "$ckpt" <<'EOF'
import sys
from depth.reproduce import calibrate_adaptive
from kpn.evaluation import load_restorer
print(calibrate_adaptive(load_restorer(sys.argv[1]), (188, 621), 0, "cpu"))
EOF
)
python -m kpn.pretrained "$ckpt" dlkpn_t --threshold "$threshold"
bash kpn/weights/shipped_tables.sh
