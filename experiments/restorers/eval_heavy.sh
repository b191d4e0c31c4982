#!/usr/bin/env bash
# The heavy tags against the default weights (docs/restorers.md, weight tags): Photoshop heavy
# and light rain over the held-out OpenCV photos (luma PSNR and SSIM), the clean photos left
# alone, and our held-out scenes with rainkitti. Writes results/restorers/heavy_tags.md.
# Usage: experiments/restorers/eval_heavy.sh [SPEC ...]   (default: the shipped default and
# heavy tags of dlkpn_t and kpn_t that exist)
set -euo pipefail
cd "$(dirname "$0")/../.."
python=${PYTHON:-python}
specs=("$@")
if [[ ${#specs[@]} -eq 0 ]]; then
    for model in dlkpn_t kpn_t; do
        specs+=("pretrained:$model")
        [[ -f kpn/weights/$model.heavy.json ]] && specs+=("pretrained:$model.heavy")
    done
fi
photos=data/opencv_photos/held_out  # experiments/restorers/fetch_opencv_photos.sh
out=results/restorers/heavy_tags.md
{
    echo "# Heavy-rain tags against the default weights"
    echo
    echo "\`experiments/restorers/eval_heavy.sh ${specs[*]}\`"
    for rain in photoshop_heavy photoshop_light; do
        for score in PSNR SSIM; do
            echo
            echo "## $rain over the held-out OpenCV photos, luma $score (rainy -> / gain / clean ->)"
            echo
            flag=()
            [[ $score == SSIM ]] && flag=(--ssim)
            $python examples/eval_real_photos.py "${specs[@]}" --folder "$photos" --rain "$rain" \
                --metric y "${flag[@]}" | grep '^|'
        done
    done
    echo
    echo "## rainkitti over our held-out scenes (8 at 188x621)"
    echo
    $python examples/eval_restorer.py "${specs[@]}" --no-timing | grep '^|'
} > "$out"
echo "wrote $out"
