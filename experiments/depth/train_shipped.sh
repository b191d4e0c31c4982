#!/usr/bin/env bash
# The shipped depth weights' whole schedule (depth/weights/): LapDepth-R18 trained clean from
# scratch, then four rain variants each fine-tuned from the clean weights by the same schedule,
# so every variant has the same budget and differs only in what it saw:
#   clean      CLEAN_STEPS on clean LaneScenes (rain preset "none"), from scratch
#   rain       +FT_STEPS with RCFLane rain ("rainkitti": streaks, darkening, central fog)
#   depth_fog  +FT_STEPS with the same rain, fog from the scene depth (td = exp(-lam * depth))
#   kpn        +FT_STEPS with the same rain, behind the frozen shipped kpn_t    (KPNDepth(S))
#   dlkpn      +FT_STEPS with the same rain, behind the frozen shipped dlkpn_t  (KPNDepth(D))
# 96x320 scenes, batch 4 (the quick main job's size). Every stage resumes (--resume auto) and is
# skipped once its last checkpoint exists: rerun the script to go on after an interruption.
# Then `python experiments/depth/ship.py` writes the fp16 weights and their cards.
#
# Usage: experiments/depth/train_shipped.sh [TRAINER ARGS...]   (e.g. --device cuda)
# Runs land in runs/depth_shipped/STAGE; PYTHON=echo prints the commands instead. STAGES="rain
# depth_fog" runs only those stages (the four fine-tunes are independent once clean is done, so
# two lanes can run side by side: OMP_NUM_THREADS=1 in each on a 2-core CPU).
set -euo pipefail
cd "$(dirname "$0")/../.."
python=${PYTHON:-python}
CLEAN_STEPS=${CLEAN_STEPS:-5000}
FT_STEPS=${FT_STEPS:-800}
root=runs/depth_shipped
common=(--model lapdepth_r18 --size 96x320 --batch 4 --eval-size 32 --eval-every 250
    --ckpt-every 250 --keep 2 --resume auto "$@")
last() { printf '%s/%s/checkpoints/ckpt_%08d.pt' "$root" "$1" "$2"; }
stages=" ${STAGES:-clean rain depth_fog kpn dlkpn} "
stage() {  # stage NAME STEPS ARGS...: train unless its last checkpoint exists or not asked for
    local name=$1 steps=$2
    shift 2
    [[ $stages == *" $name "* ]] || return 0
    if [[ ! -f $(last "$name" "$steps") ]]; then
        $python examples/train_depth.py --out "$root/$name" --steps "$steps" "${common[@]}" "$@"
    fi
}
stage clean "$CLEAN_STEPS" --rain none --lr 2e-4
init=(--init "$(last clean "$CLEAN_STEPS")" --lr 1e-4 --rain rainkitti)
stage rain "$FT_STEPS" "${init[@]}"
stage depth_fog "$FT_STEPS" "${init[@]}" --depth-fog
stage kpn "$FT_STEPS" "${init[@]}" --restorer pretrained:kpn_t
stage dlkpn "$FT_STEPS" "${init[@]}" --restorer pretrained:dlkpn_t
