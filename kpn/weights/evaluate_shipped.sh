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

# 2. Held-out scenes at 188x621 (the issue's target), rainkitti and mixed rain.
python examples/eval_restorer.py pretrained:kpn_t pretrained:dlkpn_t --adaptive \
    --json "$out/shipped_rainkitti.json" | tee "$out/shipped_rainkitti.md"
python examples/eval_restorer.py pretrained:kpn_t pretrained:dlkpn_t --rain mixed --no-timing \
    --json "$out/shipped_mixed.json" | tee "$out/shipped_mixed.md"

# 3. Real photographs (scikit-image's samples), never seen in training; RCFLane's rain, then
#    rain by kornia's and albumentations' generators (the previous weights beside them).
python examples/eval_real_photos.py pretrained:kpn_t pretrained:dlkpn_t \
    --figure docs/real_photos.png | tee "$out/real_photos.md"
for generator in rcflane kornia albumentations; do
    python examples/eval_real_photos.py pretrained:kpn_t pretrained:dlkpn_t \
        runs/r3_dlkpn_t/checkpoints/ckpt_00001400.pt --generator $generator \
        | tee "$out/real_photos_$generator.md"
done

# 4. Step scaling and the ablation (same held-out set; checkpoints every 250 or 200 steps).
python examples/eval_restorer.py runs/ship_kpn_t/checkpoints/ckpt_*.pt \
    runs/ship_dlkpn_t/checkpoints/ckpt_*.pt runs/abl_*/checkpoints/ckpt_*.pt \
    runs/ft_kpn_t/checkpoints/ckpt_*.pt runs/ft_dlkpn_t/checkpoints/ckpt_*.pt \
    runs/r3_dlkpn_t/checkpoints/ckpt_0000{0200,0400,0600,0800,1000,1200,1400}.pt \
    runs/r3_kpn_t/checkpoints/ckpt_0000{0200,0400,0600,0800,1000,1200,1400}.pt \
    runs/r4_{kpn_t,dlkpn_t}/checkpoints/ckpt_0000{0200,0400,0600,0800}.pt --no-timing \
    --json "$out/steps.json" | tee "$out/steps.md"

# 5. The cards get the held-out and real-photo figures.
python - "$out" <<'EOF'
import json, sys
from pathlib import Path
out = Path(sys.argv[1])
rows = json.loads((out / "shipped_rainkitti.json").read_text())["rows"]
for name in ("kpn_t", "dlkpn_t"):
    card = Path(f"kpn/weights/{name}.json")
    record = json.loads(card.read_text())
    record["metrics"] = {
        "held_out_188x621_rainkitti": [r for r in rows if r["method"].startswith(name)],
        "rainy_input": rows[0],
        "real_photos": "results/restorers/real_photos.md",
    }
    card.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
EOF
