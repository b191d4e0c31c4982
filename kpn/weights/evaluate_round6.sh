#!/usr/bin/env bash
# Round 6 (finetune_round6.sh: exposure-1 scenes, colour jitter only on the images left clean)
# against the shipped 5400-step weights and round 5's control (the same 600-step continuation
# of round 4's recipe, jitter on every image): held-out scenes of varied exposure (8 and 32) and
# of exposure 1 (32), and real photos under three generators. Writes results/restorers/round6_*.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=results/restorers
runs="pretrained:kpn_t runs/r6_kpn_t/checkpoints/ckpt_00000800.pt
    pretrained:dlkpn_t runs/r6_dlkpn_t/checkpoints/ckpt_00000800.pt
    ${ROUND5_CONTROL:-runs/r5c_dlkpn_t/checkpoints/ckpt_00000600.pt}"
for images in 8 32; do
    python examples/eval_restorer.py $runs --images "$images" --no-timing \
        --json "$out/round6_held_out_$images.json" | tee "$out/round6_held_out_$images.md"
done
python examples/eval_restorer.py $runs --images 32 --exposure 1 1 --no-timing \
    --json "$out/round6_held_out_32_exposure1.json" | tee "$out/round6_held_out_32_exposure1.md"
for generator in rcflane kornia albumentations; do
    python examples/eval_real_photos.py $runs --generator $generator \
        | tee "$out/round6_photos_$generator.md"
done
