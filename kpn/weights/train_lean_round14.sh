#!/usr/bin/env bash
# Round 14's lean layer 2: round 13's lean candidate (runs/r13_lean_distil, 24.38 dB on the 8
# held-out scenes, from kpn/weights/train_lean_round13.sh) given layer 1's smooth gain, offset
# and image-wide context (DLKPN(layer2_affine=True), about 0.5 % more time). Round 12b found
# that the lean layer 2 loses to the plain one away from the streaks, where the plain one
# corrects layer 1's brightness with its kernels; the affine maps start at gain 1, offset 0, so
# training starts from the candidate's output exactly. Round 12b's distillation recipe, 1200
# layer-2-only steps at lr 2e-4; one core, 2.2-2.5 s a step (47 min); resumable.
cd "$(dirname "$0")/../.."
bash kpn/weights/train_lean_round12b.sh --init runs/r13_lean_distil/checkpoints/ckpt_00001500.pt \
    --init-matching \
    --model-kwargs '{"gate": true, "gate_pool": "max", "lean": true, "layer2_affine": true}' \
    --steps 1200 --lr 2e-4 --out runs/r14_lean_affine "$@"
