#!/usr/bin/env bash
# Round 7 (finetune_round7.sh: round 6 with half the images left clean) against round 6 and
# the shipped 5400-step weights: held-out scenes of varied exposure (8 and 32) and
# of exposure 1 (32), and real photos under three generators. Writes results/restorers/round7_*.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=results/restorers
runs="pretrained:kpn_t runs/r6_kpn_t/checkpoints/ckpt_00000800.pt
    runs/r7_kpn_t/checkpoints/ckpt_00000600.pt
    pretrained:dlkpn_t runs/r6_dlkpn_t/checkpoints/ckpt_00000800.pt
    runs/r7_dlkpn_t/checkpoints/ckpt_00000600.pt"
for images in 8 32; do
    python examples/eval_restorer.py $runs --images "$images" --no-timing \
        --json "$out/round7_held_out_$images.json" | tee "$out/round7_held_out_$images.md"
done
python examples/eval_restorer.py $runs --images 32 --exposure 1 1 --no-timing \
    --json "$out/round7_held_out_32_exposure1.json" | tee "$out/round7_held_out_32_exposure1.md"
for generator in rcflane kornia albumentations; do
    python examples/eval_real_photos.py $runs --generator $generator \
        | tee "$out/round7_photos_$generator.md"
done
