#!/usr/bin/env bash
# Round 12 of both shipped restorers: 600 more steps of round 10's recipe (finetune_round10.sh)
# on scenes of varied camera exposure (LaneScenes' 0.7-1.3, as the held-out scenes are; rounds
# 6-11 trained at exposure 1). Round 12's lean runs showed what it is worth: the same run at
# exposure 1 reached 24.17 dB on the 8 scenes at step 1000, at varied exposure 24.26 by step
# 500, the gain all away from the streaks. dlkpn_t trains its layer 2 only (layer 1 and the gate
# frozen as shipped); kpn_t, which has one layer, trains whole. One core each, resumable.
# Usage: kpn/weights/finetune_round12.sh kpn_t|dlkpn_t
cd "$(dirname "$0")/../.."
set -f  # 3*scenes+deadleaves: no globbing
common="--crop 160x512 --batch 4 --lr 1e-4 --rain opaque --data 3*scenes+deadleaves
    --clean-fraction 0.5 --color-jitter 0.8 --jitter-kept-only
    --steps 600 --eval-every 200 --ckpt-every 100 --keep 20 --resume auto"
case $1 in
kpn_t) extra="--model kpn_t --init pretrained:kpn_t" ;;
dlkpn_t) extra="--model dlkpn_t --init pretrained:dlkpn_t --train-only layer2 --stage-targets
    --model-kwargs {\"gate\":true,\"gate_pool\":\"max\"}" ;;
*) echo "usage: $0 kpn_t|dlkpn_t" >&2; exit 2 ;;
esac
OMP_NUM_THREADS=1 python examples/train_restorer.py --out "runs/r12_$1" $extra $common
