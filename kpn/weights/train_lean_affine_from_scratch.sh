#!/usr/bin/env bash
# The fair test of round 14's fast layout: DLKPN(lean=True, layer2_affine=True) trained from
# scratch by the shipped schedule's first round (train_shipped.sh: 2000 steps, 96x320 crops,
# batch 4, lr 3e-4, mixed rain, 3*scenes+deadleaves, 15 % clean, layer 1 supervised by o1), so
# that its step-500/1000/2000 checkpoints compare with the shipped dlkpn_t's at equal steps
# (results/restorers/steps.md). One core, about 45 min; resumable.
cd "$(dirname "$0")/../.."
set -f  # 3*scenes+deadleaves: no globbing
OMP_NUM_THREADS=1 python examples/train_restorer.py --out runs/lean_affine_dlkpn_t \
    --model dlkpn_t --stage-targets --model-kwargs '{"lean": true, "layer2_affine": true}' \
    --crop 96x320 --batch 4 --lr 3e-4 --steps 2000 --rain mixed --data 3*scenes+deadleaves \
    --clean-fraction 0.15 --eval-every 250 --ckpt-every 250 --keep 20 --resume auto "$@"
