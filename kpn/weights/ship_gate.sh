#!/usr/bin/env bash
# Ship a gate run's checkpoint (train_gate.sh: the shipped dlkpn_t plus its rain gate) as
# dlkpn_t, calibrate the adaptive threshold (now on the gate's probability), and remake every
# README figure of the shipped weights.
# Usage: kpn/weights/ship_gate.sh runs/gate_dlkpn_t/checkpoints/ckpt_00001600.pt
set -euo pipefail
cd "$(dirname "$0")/../.."
ckpt=$1
python -m kpn.pretrained "$ckpt" dlkpn_t
threshold=$(python - <<'EOF'
import kpn
from depth.reproduce import calibrate_adaptive
print(calibrate_adaptive(kpn.create_model("dlkpn_t", pretrained=True), (188, 621), 0, "cpu"))
EOF
)
python -m kpn.pretrained "$ckpt" dlkpn_t --threshold "$threshold"
bash kpn/weights/shipped_tables.sh
