#!/usr/bin/env bash
# Round 11 as a candidate card (kpn/weights/candidates/round11/), or shipped with --ship:
# kpn_t = finetune_kpn_round11.sh's step 1600; dlkpn_t = train_lean_round11.sh's lean layer 2
# (step 4000) behind the shipped layer 1, with train_gate_round11.sh's gate (step 600, fitted
# to the same layer 1). The adaptive threshold is calibrated on that combination, and the card
# is written once (a second export would count the run's starting steps twice).
# Usage: kpn/weights/ship_round11.sh [--ship]
set -euo pipefail
cd "$(dirname "$0")/../.."
lean=runs/r11_lean/checkpoints/ckpt_00004000.pt
gate=runs/gate11_dlkpn_t/checkpoints/ckpt_00000600.pt
folder=kpn/weights/candidates/round11
[ "${1:-}" = --ship ] && folder=kpn/weights
threshold=$(python - "$lean" "$gate" <<'PY'
import sys
from depth.reproduce import calibrate_adaptive
from kpn.evaluation import load_restorer
from kpn.pretrained import with_gate_from
model = load_restorer(sys.argv[1])
model.load_state_dict(with_gate_from(model.state_dict(), sys.argv[2])[0])
print(calibrate_adaptive(model, (188, 621), 0, "cpu"))
PY
)
python - "$lean" "$gate" "$folder" "$threshold" <<'PY'
import sys
from pathlib import Path
from kpn.pretrained import export
lean, gate, folder, threshold = sys.argv[1], sys.argv[2], Path(sys.argv[3]), float(sys.argv[4])
export("runs/r11_kpn_t/checkpoints/ckpt_00001600.pt", "kpn_t", {}, folder)
print(export(lean, "dlkpn_t", {}, folder, {"threshold": threshold}, gate_from=gate))
PY
if [ "$folder" = kpn/weights ]; then bash kpn/weights/shipped_tables.sh; fi
