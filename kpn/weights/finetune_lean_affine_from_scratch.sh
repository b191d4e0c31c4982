#!/usr/bin/env bash
# Round 2 of the shipped schedule (finetune_shipped.sh: 1200 steps on 128x416 crops, 20 % clean,
# a fresh cosine from lr 2e-4, layer 1 supervised by o1) for the from-scratch lean + affine
# dlkpn_t (train_lean_affine_from_scratch.sh), so that its step 3200 compares with the shipped
# run's (results/restorers/steps.md). Resumable.
cd "$(dirname "$0")/../.."
set -f  # 3*scenes+deadleaves: no globbing
python examples/train_restorer.py --out runs/ft_lean_affine_dlkpn_t \
    --model dlkpn_t --stage-targets --model-kwargs '{"lean": true, "layer2_affine": true}' \
    --init runs/lean_affine_dlkpn_t/checkpoints/ckpt_00002000.pt \
    --crop 128x416 --batch 4 --lr 2e-4 --steps 1200 --rain mixed --data 3*scenes+deadleaves \
    --clean-fraction 0.2 --eval-every 250 --ckpt-every 250 --keep 20 --resume auto "$@"
