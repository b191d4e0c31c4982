#!/usr/bin/env bash
# Round 12b: round 11's lean layer 2 distilled from the shipped plain one on scenes of varied
# camera exposure (LaneScenes' 0.7-1.3, as the held-out scenes are). Round 12's runs at exposure
# 1 showed why: the lean candidate beats the shipped dlkpn_t on the trainer's exposure-1 held-out
# set (21.08 against 20.25 dB) yet loses on the varied-exposure 188x621 scenes, all of it away
# from the streaks, where the plain layer 2 corrects layer 1's brightness and the lean one never
# saw a scene that needed it. 1500 layer-2-only steps, lr 1e-4, teacher weight 1; one core,
# about 2.9 s a step; resumable.
# Usage: kpn/weights/train_lean_round12b.sh [train_restorer.py options, which override these]
cd "$(dirname "$0")/../.."
set -f  # 3*scenes+deadleaves: no globbing
OMP_NUM_THREADS=1 python examples/train_restorer.py --out runs/r12b_lean_distil --model dlkpn_t \
    --init kpn/weights/candidates/round11_lean/dlkpn_t.json --train-only layer2 --stage-targets \
    --model-kwargs '{"gate": true, "gate_pool": "max", "lean": true}' \
    --teacher pretrained:dlkpn_t --teacher-weight 1 \
    --crop 160x512 --batch 4 --lr 1e-4 --rain opaque --data 3*scenes+deadleaves \
    --clean-fraction 0.5 --color-jitter 0.8 --jitter-kept-only \
    --steps 1500 --eval-every 500 --ckpt-every 100 --keep 20 --resume auto "$@"
