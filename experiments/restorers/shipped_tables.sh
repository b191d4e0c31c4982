#!/usr/bin/env bash
# Every README figure of the shipped weights: held-out scenes, real photos, the cards' metrics.
# Usage: experiments/restorers/shipped_tables.sh [RESTORER...]   (extra restorers for the photo tables)
set -euo pipefail
cd "$(dirname "$0")/../.."
out=results/restorers
mkdir -p "$out"

# 1. Held-out scenes at 188x621 (the issue's target), rainkitti and mixed rain.
python examples/eval_restorer.py pretrained:kpn_t pretrained:dlkpn_t --adaptive --repeats 10 \
    --json "$out/shipped_rainkitti.json" | tee "$out/shipped_rainkitti.md"
python examples/eval_restorer.py pretrained:kpn_t pretrained:dlkpn_t --rain mixed --no-timing \
    --json "$out/shipped_mixed.json" | tee "$out/shipped_mixed.md"

# 2. Real photographs (scikit-image's samples), never seen in training; RCFLane's rain, then
#    rain by kornia's and albumentations' generators (any RESTORER given beside them).
python examples/eval_real_photos.py pretrained:kpn_t pretrained:dlkpn_t \
    --figure docs/real_photos.png --clean-figure docs/clean_photos.png | tee "$out/real_photos.md"
for generator in rcflane kornia albumentations; do
    python examples/eval_real_photos.py pretrained:kpn_t pretrained:dlkpn_t "$@" \
        --generator $generator | tee "$out/real_photos_$generator.md"
done

# 2b. OpenCV's held-out photos (experiments/restorers/fetch_opencv_photos.sh), where they are here.
if [ -d data/opencv_photos/held_out ]; then
    for generator in rcflane kornia; do
        python examples/eval_real_photos.py pretrained:kpn_t pretrained:dlkpn_t "$@" \
            --folder data/opencv_photos/held_out --generator $generator \
            | tee "$out/opencv_photos_$generator.md"
    done
fi

# 3. The cards get the held-out and real-photo figures.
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
