#!/usr/bin/env bash
# Ship the heavy-rain tags once train_heavy.sh has reached its last step (5000): the last
# checkpoints of runs/heavy_kpn_t and runs/heavy_dlkpn_t become kpn/weights/kpn_t.heavy.* and
# dlkpn_t.heavy.* (fp16 weights, card with config, history and SHA-256); the default tags stay.
# dlkpn_t.heavy's adaptive threshold is calibrated as the default's was: halfway between its
# gate's mean probability on clean and on rained calibration scenes (paper.reproduce).
# Then measure them (docs/restorers.md, heavy tags):
#   bash experiments/restorers/eval_heavy.sh   (writes results/restorers/heavy_tags.md)
set -euo pipefail
cd "$(dirname "$0")/../.."
steps=${STEPS:-5000}
for model in ${MODELS:-kpn_t dlkpn_t}; do  # MODELS=kpn_t: one of them
    ckpt=$(printf 'runs/heavy_%s/checkpoints/ckpt_%08d.pt' "$model" "$steps")
    [[ -f $ckpt ]] || { echo "$0: $ckpt missing: train_heavy.sh has not finished" >&2; exit 2; }
    extra=()
    if [[ $model == dlkpn_t ]]; then
        threshold=$(PYTHONPATH=examples ${PYTHON:-python} - "$ckpt" <<'EOF'
import sys

from kpn import load_restorer
from paper.reproduce import calibrate_adaptive

print(calibrate_adaptive(load_restorer(sys.argv[1]), (188, 621), 0, "cpu"))
EOF
        )
        extra=(--threshold "$threshold")
    fi
    metrics=experiments/restorers/heavy_metrics_$model.json  # eval_heavy.sh's means, if written
    [[ -f $metrics ]] && extra+=(--metrics "$metrics")
    kpn ship "$ckpt" "$model" --tag heavy "${extra[@]}"
done
