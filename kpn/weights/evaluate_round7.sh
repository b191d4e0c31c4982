#!/usr/bin/env bash
# Round 7 (finetune_round7.sh: round 6 with half the images left clean) against round 6 and
# the shipped 5400-step weights. Writes results/restorers/round7_*.md (evaluate_round.sh).
cd "$(dirname "$0")"
exec ./evaluate_round.sh round7 pretrained:kpn_t runs/r6_kpn_t/checkpoints/ckpt_00000800.pt \
    runs/r7_kpn_t/checkpoints/ckpt_00000600.pt \
    pretrained:dlkpn_t runs/r6_dlkpn_t/checkpoints/ckpt_00000800.pt \
    runs/r7_dlkpn_t/checkpoints/ckpt_00000600.pt
