#!/usr/bin/env bash
# Round 11: a lean layer 2 for the shipped dlkpn_t (DLKPN(lean=True): one full-resolution conv,
# a 12-channel last decoder block, 1x1 fusion; about two thirds of the plain layer 2's time),
# trained alone (--train-only layer2) behind the shipped layer 1 and rain gate, which stay as
# they are. The layer-2 tensors whose shapes did not change start from the shipped ones
# (--init-matching); the new ones start as the identity. Round 10's data and rain, one core,
# about 1.4 s a step on the 2-core CPU (layer 1 runs without gradients); resumable.
cd "$(dirname "$0")/../.."
set -f  # 3*scenes+deadleaves: no globbing
OMP_NUM_THREADS=1 python examples/train_restorer.py --out runs/r11_lean --model dlkpn_t \
    --init pretrained:dlkpn_t --init-matching --train-only layer2 --stage-targets \
    --model-kwargs '{"gate": true, "gate_pool": "max", "lean": true}' \
    --crop 160x512 --batch 4 --lr 3e-4 --rain opaque --data 3*scenes+deadleaves \
    --clean-fraction 0.5 --color-jitter 0.8 --jitter-kept-only --scene-exposure 1 1 \
    --steps 4000 --eval-every 500 --ckpt-every 100 --keep 20 --resume auto
