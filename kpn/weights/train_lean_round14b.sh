#!/usr/bin/env bash
# Round 14b: round 14's lean + affine candidate trained on with the teacher's weight halved
# (0.5 instead of 1), so the truth counts for more now that the student is within 0.2 dB of
# its teacher (the plain layer 2); 600 layer-2-only steps at lr 1e-4. One core, about 25 min.
cd "$(dirname "$0")/../.."
bash kpn/weights/train_lean_round12b.sh \
    --init kpn/weights/candidates/round14_lean_affine/dlkpn_t.json \
    --model-kwargs '{"gate": true, "gate_pool": "max", "lean": true, "layer2_affine": true}' \
    --teacher-weight 0.5 --steps 600 --eval-every 300 --out runs/r14b_lean_affine "$@"
