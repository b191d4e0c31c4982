#!/usr/bin/env bash
# Round 14's rain gate: round 13's recipe (the shipped gate fine-tuned alone on the "sparse"
# mixture, 600 steps at lr 5e-4, max pooling; the restorer untouched) with real photographs in
# every batch: a quarter of each batch is a crop of OpenCV's twelve training photos
# (kpn/weights/fetch_opencv_photos.sh), clean or rained like the rest. Round 13's gate learnt to
# see kornia-like drops on our scenes but not on photographs. One core, about 30 min;
# resumable.
set -euo pipefail
cd "$(dirname "$0")/../.."
test -d data/opencv_photos/train || bash kpn/weights/fetch_opencv_photos.sh
bash kpn/weights/train_gate.sh --model-kwargs '{"gate": true, "gate_pool": "max"}' \
    --data '2*scenes+deadleaves+folder:data/opencv_photos/train' \
    --rain sparse --steps 600 --lr 5e-4 --out runs/gate14_dlkpn_t "$@"
