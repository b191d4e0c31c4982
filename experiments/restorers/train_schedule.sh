#!/usr/bin/env bash
# The shipped restorers' whole schedule, from scratch, for any KPN or DLKPN variant: seven rounds
# (2000 steps at 96x320, 1200 at 128x416, 4200 at 160x512: 7400 steps in all, each round's rain,
# clean share, colour jitter and learning rate as the shipped kpn_t and dlkpn_t had them), then
# for a DLKPN the gate refit (1000 gate-only steps). The round table below is the whole record;
# the round-by-round history is in docs/research/training-log.md. Each round starts from the last
# checkpoint of the one before, is resumable, and is skipped once its last checkpoint exists:
# rerun the script to go on. Two sessions a model on the 2-core CPU, minutes on a GPU.
#
# Usage: experiments/restorers/train_schedule.sh MODEL NAME [MODEL_KWARGS_JSON [TRAINER ARGS...]]
#   e.g. experiments/restorers/train_schedule.sh dlkpn_s s_dlkpn '{}' --device cuda
#        experiments/restorers/train_schedule.sh kpn_s s_kpn '{}' --device cuda
# Runs land in runs/NAME_r1 ... runs/NAME_r10 (and runs/NAME_gate); PYTHON=echo prints the
# commands instead of running them.
set -euo pipefail
cd "$(dirname "$0")/../.."
set -f  # 3*scenes+deadleaves: no globbing
[[ $# -ge 2 ]] || { echo "usage: $0 MODEL NAME [MODEL_KWARGS_JSON [TRAINER ARGS...]]" >&2; exit 2; }
model=$1 name=$2 kwargs=${3:-"{}"}
shift $(($# < 3 ? $# : 3))
extra=("$@")
python=${PYTHON:-python}
case $model in
dlkpn*) dual=1 ;;
kpn*) dual=0 ;;
*) echo "$0: MODEL: expected a kpn_* or dlkpn_* variant, got $model" >&2; exit 2 ;;
esac
with() {  # with JSON_PAIRS: KWARGS with these settings added (a later key wins)
    local body=${kwargs%\}}
    [[ $body == "{" ]] || body+=", "
    printf '%s%s}' "$body" "$1"
}
restorer=(--model-kwargs "$kwargs")
if ((dual)); then  # layer 1 supervised by RCFLane's o1; the rain gate comes in round 10
    restorer=(--model-kwargs "$(with '"gate": false')" --stage-targets)
fi
gated=$(with '"gate": true, "gate_pool": "max"')  # the shipped dlkpn_t's max-pooled gate
ckpt() { printf 'runs/%s_%s/checkpoints/ckpt_%08d.pt' "$name" "$1" "$2"; }
previous=()  # --init of the next round: the last checkpoint of the one before
round() {  # round ID STEPS ARGS...: train unless its last checkpoint exists
    local id=$1 steps=$2
    shift 2
    if [[ ! -f $(ckpt "$id" "$steps") ]]; then
        $python examples/train_restorer.py --out "runs/${name}_$id" --model "$model" \
            --steps "$steps" --data 3*scenes+deadleaves --batch 4 --keep 20 --resume auto \
            "${previous[@]}" "$@" "${extra[@]}"
    fi
    previous=(--init "$(ckpt "$id" "$steps")")
}
mixed=(--rain mixed "${restorer[@]}")
jitter=(--color-jitter 0.8 --jitter-kept-only --scene-exposure 1 1)
every250=(--eval-every 250 --ckpt-every 250)
every200=(--eval-every 200 --ckpt-every 100)
round r1 2000 "${mixed[@]}" --crop 96x320 --lr 3e-4 --clean-fraction 0.15 "${every250[@]}"
round r2 1200 "${mixed[@]}" --crop 128x416 --lr 2e-4 --clean-fraction 0.2 "${every250[@]}"
round r3 1400 "${mixed[@]}" --crop 160x512 --lr 1.5e-4 --clean-fraction 0.3 "${every200[@]}"
round r4 800 "${mixed[@]}" --crop 160x512 --lr 1.5e-4 --clean-fraction 0.3 --color-jitter 0.8 \
    "${every200[@]}"
round r6 800 "${mixed[@]}" --crop 160x512 --lr 1e-4 --clean-fraction 0.3 "${jitter[@]}" \
    "${every200[@]}"
round r7 600 "${mixed[@]}" --crop 160x512 --lr 1e-4 --clean-fraction 0.5 "${jitter[@]}" \
    "${every200[@]}"
if ((dual)); then  # round 10 trains the gate alongside, then refits it alone (batch 8)
    round r10 600 --rain opaque --model-kwargs "$gated" --stage-targets --gate-weight 1 \
        --crop 160x512 --lr 1e-4 --clean-fraction 0.5 "${jitter[@]}" "${every200[@]}"
    round gate 1000 --rain opaque --model-kwargs "$gated" --gate-only --gate-weight 1 \
        --crop 160x512 --batch 8 --lr 1e-3 --clean-fraction 0.5 --color-jitter 0.8 \
        "${every200[@]}"
else
    round r10 600 --rain opaque "${restorer[@]}" --crop 160x512 --lr 1e-4 --clean-fraction 0.5 \
        "${jitter[@]}" "${every200[@]}"
fi
