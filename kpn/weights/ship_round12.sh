#!/usr/bin/env bash
# Round 12's lean candidate: a lean layer-2 checkpoint (train_lean_round12b.sh) as a weight card
# with its adaptive threshold calibrated, in kpn/weights/candidates/round12_lean.
# Usage: kpn/weights/ship_round12.sh [CHECKPOINT]
set -euo pipefail
cd "$(dirname "$0")/../.."
checkpoint=${1:-runs/r12b_lean_distil/checkpoints/ckpt_00001500.pt}
python - "$checkpoint" kpn/weights/candidates/round12_lean <<'PY'
import sys
from depth.reproduce import calibrate_adaptive
from kpn.evaluation import load_restorer
from kpn.pretrained import export
checkpoint, folder = sys.argv[1], sys.argv[2]
threshold = calibrate_adaptive(load_restorer(checkpoint), (188, 621), 0, "cpu")
print(export(checkpoint, "dlkpn_t", {}, folder, {"threshold": threshold}))
PY
