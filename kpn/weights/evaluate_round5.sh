#!/usr/bin/env bash
# Round 5's ablation (finetune_round5.sh, ablation_round5.sh, ablation_exposure.py): the shipped
# 5400-step weights against 600 more steps of round 4's recipe with and without the streak
# weight, with the 'wide' mixture, and on scenes of one exposure without colour jitter;
# held-out scenes (8 and 32 images, the PSNR split into streak pixels and the rest; 32 more at
# exposure 1) and real photos under three generators. Writes results/restorers/round5_*.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=results/restorers
r4=runs/r4_dlkpn_t/checkpoints/ckpt_00000800.pt
runs="$r4 runs/r5c_dlkpn_t/checkpoints/ckpt_00000600.pt runs/r5_dlkpn_t/checkpoints/ckpt_00000600.pt
    runs/r5w_dlkpn_t/checkpoints/ckpt_00000600.pt runs/r5e_dlkpn_t/checkpoints/ckpt_00000600.pt
    runs/r4_kpn_t/checkpoints/ckpt_00000800.pt
    runs/r5_kpn_t/checkpoints/ckpt_00000600.pt"
for images in 8 32; do
    python examples/eval_restorer.py $runs --images "$images" --no-timing \
        --json "$out/round5_held_out_$images.json" | tee "$out/round5_held_out_$images.md"
done
python examples/eval_restorer.py $runs --images 32 --exposure 1 1 --no-timing \
    --json "$out/round5_held_out_32_exposure1.json" | tee "$out/round5_held_out_32_exposure1.md"
for generator in rcflane kornia albumentations; do
    python examples/eval_real_photos.py $runs --generator $generator \
        | tee "$out/round5_photos_$generator.md"
done
