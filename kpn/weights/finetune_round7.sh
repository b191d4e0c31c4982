#!/usr/bin/env bash
# Round 7 of both shipped restorers: 600 more steps of round 6's recipe (finetune_round6.sh:
# exposure-1 scenes, colour jitter only on the images left clean) from its step 800, with half
# of the images left clean (--clean-fraction 0.5, was 0.3): more identity examples of every
# colour, for clean photos. One core each, about 45 minutes on the 2-core CPU; resumable.
cd "$(dirname "$0")/../.."
set -f  # $common holds 3*scenes+deadleaves: no globbing
common="--crop 160x512 --batch 4 --lr 1e-4 --rain mixed --data 3*scenes+deadleaves
    --clean-fraction 0.5 --color-jitter 0.8 --jitter-kept-only --scene-exposure 1 1
    --steps 600 --eval-every 200 --ckpt-every 100 --keep 20 --resume auto"
train() { OMP_NUM_THREADS=1 python examples/train_restorer.py $common "$@"; }
train --out runs/r7_dlkpn_t --model dlkpn_t --stage-targets \
    --init runs/r6_dlkpn_t/checkpoints/ckpt_00000800.pt > runs/r7_dlkpn_t.txt 2>&1 &
train --out runs/r7_kpn_t --model kpn_t \
    --init runs/r6_kpn_t/checkpoints/ckpt_00000800.pt > runs/r7_kpn_t.txt 2>&1 &
wait
