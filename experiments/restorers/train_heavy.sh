#!/usr/bin/env bash
# The heavy-rain weight tags (dlkpn_t.heavy, kpn_t.heavy): the shipped kpn_t and dlkpn_t (with
# its max-pooled rain gate, trained on) fine-tuned on benchmark-style heavy rain, 5000 steps at
# 128x416, batch 4: half the rained images Photoshop heavy rain, a quarter Photoshop light, a
# quarter RCFLane "mixed", 30 % left clean; clean images from our scenes, dead leaves and the
# OpenCV training photos (fetch_opencv_photos.sh; the held-out ones are never read). Resumable:
# rerun to go on (--resume auto). Both at once on 2 cores, one thread each, at the lowest CPU
# priority so that the machine stays usable (about 2.5 s a step each on the 2-core CPU).
# MODELS=dlkpn_t OMP_NUM_THREADS=2 trains one of them on both cores. Runs land in runs/heavy_kpn_t and runs/heavy_dlkpn_t; experiments/restorers/ship_heavy.sh
# turns their last checkpoints into the weight tags.
set -euo pipefail
cd "$(dirname "$0")/../.."
set -f  # 2*scenes+...: no globbing
common=(--rain "mixed+2*photoshop_heavy+photoshop_light" --clean-fraction 0.3
    --data "2*scenes+deadleaves+folder:data/opencv_photos/train" --crop 128x416 --batch 4
    --steps 5000 --lr 2e-4 --eval-every 500 --ckpt-every 100 --keep 3 --resume auto "$@")
python=${PYTHON:-python}
models=${MODELS:-kpn_t dlkpn_t}  # MODELS=dlkpn_t OMP_NUM_THREADS=2: one run on both cores
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}  # two runs on two cores: one thread each
for model in $models; do
    case $model in
    kpn_t) extra=(--init pretrained:kpn_t) ;;
    dlkpn_t) extra=(--model-kwargs '{"gate": true, "gate_pool": "max"}' --init pretrained:dlkpn_t
        --stage-targets) ;;
    *) echo "$0: MODELS: expected kpn_t and/or dlkpn_t, got $model" >&2; exit 2 ;;
    esac
    nice -n 19 $python examples/train_restorer.py --out "runs/heavy_$model" --model "$model" \
        "${extra[@]}" "${common[@]}" &
done
wait
