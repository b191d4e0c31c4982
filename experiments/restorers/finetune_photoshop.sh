#!/usr/bin/env bash
# Fine-tune the shipped kpn_t and dlkpn_t (and its rain gate) on benchmark-style Photoshop rain
# beside RCFLane's mixture, from today's weights, the same budget for both (issue 30): 1200
# steps at 128x416, batch 4, half the batch Photoshop heavy rain, a quarter light, a quarter
# RCFLane "mixed"; 30 % clean. Needs the OpenCV photos (fetch_opencv_photos.sh). Resumable:
# rerun to go on. Runs land in runs/ps_kpn_t and runs/ps_dlkpn_t; both run at once on 2 cores
# (about 50 minutes, one thread each).
set -euo pipefail
cd "$(dirname "$0")/../.."
set -f  # 2*scenes+...: no globbing
common=(--rain "mixed+2*photoshop_heavy+photoshop_light" --clean-fraction 0.3
    --data "2*scenes+deadleaves+folder:data/opencv_photos/train" --crop 128x416 --batch 4
    --steps 1200 --lr 2e-4 --eval-every 200 --ckpt-every 100 --keep 10 --resume auto "$@")
python=${PYTHON:-python}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}  # two runs on two cores: one thread each
$python examples/train_restorer.py --out runs/ps_kpn_t --model kpn_t --init pretrained:kpn_t \
    "${common[@]}" &
$python examples/train_restorer.py --out runs/ps_dlkpn_t --model dlkpn_t \
    --init pretrained:dlkpn_t --stage-targets "${common[@]}" &
wait
