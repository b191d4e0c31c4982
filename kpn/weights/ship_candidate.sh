#!/usr/bin/env bash
# A dlkpn_t checkpoint as a candidate weight card (not the shipped one) with its adaptive
# threshold calibrated on held-out scenes: FOLDER/dlkpn_t.pt and FOLDER/dlkpn_t.json.
# Usage: kpn/weights/ship_candidate.sh CHECKPOINT FOLDER
set -euo pipefail
cd "$(dirname "$0")/../.."
python - "$1" "$2" <<'PY'
import sys
from depth.reproduce import calibrate_adaptive
from kpn.evaluation import load_restorer
from kpn.pretrained import export
checkpoint, folder = sys.argv[1], sys.argv[2]
threshold = calibrate_adaptive(load_restorer(checkpoint), (188, 621), 0, "cpu")
print(export(checkpoint, "dlkpn_t", {}, folder, {"threshold": threshold}))
PY
