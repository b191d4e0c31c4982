#!/usr/bin/env bash
# Round 11's lean candidate: train_lean_round11.sh's step 4000 (a lean layer 2 behind the
# shipped layer 1 and rain gate) as a weight card in kpn/weights/candidates/round11_lean, with
# its adaptive threshold calibrated. Measured, not shipped (README, round 11); a later run can
# start from it: --init kpn/weights/candidates/round11_lean/dlkpn_t.json.
# Usage: kpn/weights/ship_round11.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
python - runs/r11_lean/checkpoints/ckpt_00004000.pt kpn/weights/candidates/round11_lean <<'PY'
import sys
from depth.reproduce import calibrate_adaptive
from kpn.evaluation import load_restorer
from kpn.pretrained import export
checkpoint, folder = sys.argv[1], sys.argv[2]
threshold = calibrate_adaptive(load_restorer(checkpoint), (188, 621), 0, "cpu")
print(export(checkpoint, "dlkpn_t", {}, folder, {"threshold": threshold}))
PY
