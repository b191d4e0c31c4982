#!/usr/bin/env bash
# One fine-tune round's evaluation: held-out scenes of varied exposure (8 and 32) and of
# exposure 1 (32), then real photos under three generators, for every restorer given, and
# OpenCV's held-out photos (kpn/weights/fetch_opencv_photos.sh) under two where they are here.
# Usage: kpn/weights/evaluate_round.sh PREFIX RESTORER...   (writes results/restorers/PREFIX_*.md)
set -euo pipefail
cd "$(dirname "$0")/../.."
out=results/restorers
prefix=$1
shift
for images in 8 32; do
    python examples/eval_restorer.py "$@" --images "$images" --no-timing \
        --json "$out/${prefix}_held_out_$images.json" | tee "$out/${prefix}_held_out_$images.md"
done
python examples/eval_restorer.py "$@" --images 32 --exposure 1 1 --no-timing \
    --json "$out/${prefix}_held_out_32_exposure1.json" \
    | tee "$out/${prefix}_held_out_32_exposure1.md"
for generator in rcflane kornia albumentations; do
    python examples/eval_real_photos.py "$@" --generator $generator \
        | tee "$out/${prefix}_photos_$generator.md"
done
if [ -d data/opencv_photos/held_out ]; then
    for generator in rcflane kornia; do
        python examples/eval_real_photos.py "$@" --folder data/opencv_photos/held_out \
            --generator $generator | tee "$out/${prefix}_opencv_photos_$generator.md"
    done
fi
