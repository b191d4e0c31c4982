#!/usr/bin/env bash
# Round 5's ablation (finetune_round5.sh, ablation_round5.sh, ablation_exposure.py): the shipped
# 5400-step weights against 600 more steps of round 4's recipe with and without the streak
# weight, with the 'wide' mixture, and on scenes of one exposure without colour jitter.
# Writes results/restorers/round5_*.md (evaluate_round.sh).
cd "$(dirname "$0")"
exec ./evaluate_round.sh round5 runs/r4_dlkpn_t/checkpoints/ckpt_00000800.pt \
    runs/r5c_dlkpn_t/checkpoints/ckpt_00000600.pt runs/r5_dlkpn_t/checkpoints/ckpt_00000600.pt \
    runs/r5w_dlkpn_t/checkpoints/ckpt_00000600.pt runs/r5e_dlkpn_t/checkpoints/ckpt_00000600.pt \
    runs/r4_kpn_t/checkpoints/ckpt_00000800.pt runs/r5_kpn_t/checkpoints/ckpt_00000600.pt
