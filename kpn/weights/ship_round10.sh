#!/usr/bin/env bash
# Ship round 10: kpn_t = finetune_round10.sh's step 600, dlkpn_t = its step 600 with the gate
# refitted by train_gate_round10.sh (step 1000); the adaptive threshold calibrated on that
# checkpoint, then every README figure (shipped_tables.sh). Each card is written once: both runs
# start from pretrained:NAME, whose steps the export reads, so a second export after the first
# had replaced the card would count round 10's steps twice.
# Usage: kpn/weights/ship_round10.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
dlkpn=runs/gate10_dlkpn_t/checkpoints/ckpt_00001000.pt
threshold=$(python - "$dlkpn" <<'EOF_PY'
import sys
from depth.reproduce import calibrate_adaptive
from kpn.evaluation import load_restorer
print(calibrate_adaptive(load_restorer(sys.argv[1]), (188, 621), 0, "cpu"))
EOF_PY
)
python -m kpn.pretrained runs/r10_kpn_t/checkpoints/ckpt_00000600.pt kpn_t
python -m kpn.pretrained "$dlkpn" dlkpn_t --threshold "$threshold"
bash kpn/weights/shipped_tables.sh
