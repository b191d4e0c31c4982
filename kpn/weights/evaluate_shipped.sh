#!/usr/bin/env bash
# Export the shipped weights from two checkpoints (train_shipped.sh, finetune_shipped.sh,
# finetune_round3.sh, finetune_round4.sh) and make every figure the README gives for them.
# Usage: kpn/weights/evaluate_shipped.sh KPN_CHECKPOINT DLKPN_CHECKPOINT
#   today: runs/r4_kpn_t/checkpoints/ckpt_00000800.pt runs/r4_dlkpn_t/checkpoints/ckpt_00000800.pt
set -euo pipefail
cd "$(dirname "$0")/../.."
kpn_ckpt=$1
dlkpn_ckpt=$2
out=results/restorers
mkdir -p "$out"

# 1. Export; DLKPN's adaptive threshold is calibrated on scenes that are neither training nor test.
python -m kpn.pretrained "$kpn_ckpt" kpn_t
python -m kpn.pretrained "$dlkpn_ckpt" dlkpn_t
threshold=$(python - <<'EOF'
import kpn
from depth.reproduce import calibrate_adaptive
print(calibrate_adaptive(kpn.create_model("dlkpn_t", pretrained=True), (188, 621), 0, "cpu"))
EOF
)
python -m kpn.pretrained "$dlkpn_ckpt" dlkpn_t --threshold "$threshold"

# 2-3. Held-out scenes, real photographs (the previous weights beside them) and the cards.
bash kpn/weights/shipped_tables.sh runs/r3_dlkpn_t/checkpoints/ckpt_00001400.pt

# 4. Step scaling and the ablation (same held-out set; checkpoints every 250 or 200 steps).
python examples/eval_restorer.py runs/ship_kpn_t/checkpoints/ckpt_*.pt \
    runs/ship_dlkpn_t/checkpoints/ckpt_*.pt runs/abl_*/checkpoints/ckpt_*.pt \
    runs/ft_kpn_t/checkpoints/ckpt_*.pt runs/ft_dlkpn_t/checkpoints/ckpt_*.pt \
    runs/r3_dlkpn_t/checkpoints/ckpt_0000{0200,0400,0600,0800,1000,1200,1400}.pt \
    runs/r3_kpn_t/checkpoints/ckpt_0000{0200,0400,0600,0800,1000,1200,1400}.pt \
    runs/r4_{kpn_t,dlkpn_t}/checkpoints/ckpt_0000{0200,0400,0600,0800}.pt --no-timing \
    --json "$out/steps.json" | tee "$out/steps.md"

