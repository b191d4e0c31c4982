#!/usr/bin/env bash
# Real photographs beyond scikit-image's five: OpenCV's sample images, from Debian's opencv-doc
# package (96 MB; the package registry is the one network source a session has). Twelve go to
# data/opencv_photos/train (round 14's gate sees them, clean and rained) and seven outdoor and
# street scenes to data/opencv_photos/held_out, which no training reads: eval_real_photos.py
# --folder data/opencv_photos/held_out. Not committed (data/ is ignored): each has its own
# licence in the package. Synthetic images, grey calibration shots and photos narrower than the
# 512-px training crop (butterfly, smarties) are left out; aloeR, leuvenB and graf3 are other
# views of training photos.
set -euo pipefail
cd "$(dirname "$0")/../.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
(cd "$work" && apt-get download opencv-doc >/dev/null && dpkg -x opencv-doc_*.deb x)
src="$work/x/usr/share/doc/opencv-doc/examples/data"
mkdir -p data/opencv_photos/train data/opencv_photos/held_out
for name in aero1.jpg aloeL.jpg apple.jpg baboon.jpg board.jpg ela_original.jpg fruits.jpg \
    graf1.png left.jpg messi5.jpg rubberwhale1.png stuff.jpg; do
    cp "$src/$name" data/opencv_photos/train/
done
for name in aero3.jpg building.jpg home.jpg leuvenA.jpg licenseplate_motion.jpg orange.jpg \
    squirrel_cls.jpg; do
    cp "$src/$name" data/opencv_photos/held_out/
done
ls data/opencv_photos/*
