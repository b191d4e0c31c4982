#!/usr/bin/env bash
# Rounds 3, 4, 6, 7 and 10 of the shipped schedule (finetune_round{3,4,6,7,10}.sh: 4200 steps,
# 160x512 crops) for the from-scratch lean + affine dlkpn_t, from its step 3200
# (finetune_lean_affine_from_scratch.sh's step 1200, or the committed card of it on a fresh
# machine), so that it ends at the shipped dlkpn_t's 7400 steps on the same data and recipe.
# Then round 10's gate refit (train_gate_round10.sh's recipe, gate-only). Every round is
# resumable and a finished one is skipped, so rerun the script to go on. Both cores: 1.6-1.9 s
# a step, 2 h 14 min for the five restorer rounds on the 2-core CPU (round 15 stopped there:
# 0.51 dB behind the plain layer 2 at step 7400, so the gate refit was not run).
set -euo pipefail
cd "$(dirname "$0")/../.."
set -f  # 3*scenes+deadleaves: no globbing
lean='"lean": true, "layer2_affine": true'
gated="{$lean, \"gate\": true, \"gate_pool\": \"max\"}"
start=runs/ft_lean_affine_dlkpn_t/checkpoints/ckpt_00001200.pt
[[ -f $start ]] || start=kpn/weights/candidates/round14_from_scratch_3200/dlkpn_t.json
common=(--model dlkpn_t --crop 160x512 --batch 4 --data 3*scenes+deadleaves
    --eval-every 200 --ckpt-every 100 --keep 20 --resume auto)
jitter=(--color-jitter 0.8 --jitter-kept-only --scene-exposure 1 1)
ckpt() { printf 'runs/%s/checkpoints/ckpt_%08d.pt' "$1" "$2"; }
round() {  # round NAME STEPS INIT ARGS...: train unless its last checkpoint exists
    local name=$1 steps=$2 init=$3
    shift 3
    [[ -f $(ckpt "$name" "$steps") ]] && return
    python examples/train_restorer.py --out "runs/$name" --steps "$steps" --init "$init" \
        "${common[@]}" "$@" > "runs/$name.txt" 2>&1
}
restorer=(--stage-targets --model-kwargs "{$lean}")
round la3 1400 "$start" "${restorer[@]}" --lr 1.5e-4 --rain mixed --clean-fraction 0.3
round la4 800 "$(ckpt la3 1400)" "${restorer[@]}" --lr 1.5e-4 --rain mixed --clean-fraction 0.3 \
    --color-jitter 0.8
round la6 800 "$(ckpt la4 800)" "${restorer[@]}" --lr 1e-4 --rain mixed --clean-fraction 0.3 \
    "${jitter[@]}"
round la7 600 "$(ckpt la6 800)" "${restorer[@]}" --lr 1e-4 --rain mixed --clean-fraction 0.5 \
    "${jitter[@]}"
round la10 600 "$(ckpt la7 600)" --stage-targets --model-kwargs "$gated" --gate-weight 1 \
    --lr 1e-4 --rain opaque --clean-fraction 0.5 "${jitter[@]}"
# The gate refit, as train_gate_round10.sh: no stage targets, batch 8 (overrides common's 4).
round la10_gate 1000 "$(ckpt la10 600)" --model-kwargs "$gated" --gate-only --gate-weight 1 \
    --lr 1e-3 --rain opaque --clean-fraction 0.5 --color-jitter 0.8 --batch 8
