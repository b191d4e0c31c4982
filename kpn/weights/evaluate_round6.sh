#!/usr/bin/env bash
# Round 6 (finetune_round6.sh: exposure-1 scenes, colour jitter only on the images left clean)
# against the shipped 5400-step weights and round 5's control (the same 600-step continuation
# of round 4's recipe, jitter on every image). Writes results/restorers/round6_*.md
# (evaluate_round.sh).
cd "$(dirname "$0")"
exec ./evaluate_round.sh round6 pretrained:kpn_t runs/r6_kpn_t/checkpoints/ckpt_00000800.pt \
    pretrained:dlkpn_t runs/r6_dlkpn_t/checkpoints/ckpt_00000800.pt \
    "${ROUND5_CONTROL:-runs/r5c_dlkpn_t/checkpoints/ckpt_00000600.pt}"
