#!/usr/bin/env bash
# The shipped-weight runs and the ablation runs: same data, rain, lr schedule (2000 steps), one
# core each. Ablation runs are stopped after their step-500 checkpoint (watch loop below).
cd "$(dirname "$0")/../.."
common="--crop 96x320 --batch 4 --lr 3e-4 --steps 2000 --rain mixed --data 3*scenes+deadleaves --clean-fraction 0.15 --eval-every 250 --ckpt-every 250 --keep 20 --resume auto"
run() { name=$1; shift; OMP_NUM_THREADS=1 nohup python examples/train_restorer.py --out runs/$name $common "$@" > runs/$name.txt 2>&1 & }
run ship_dlkpn_t --model dlkpn_t --stage-targets
run ship_kpn_t --model kpn_t
run abl_kpn_t_offset --model kpn_t --model-kwargs '{"affine": true, "global_context": true}'
run abl_dlkpn_t_plain --model dlkpn_t --model-kwargs '{"affine": false}'
run abl_dlkpn_t_nostage --model dlkpn_t  # no o1 stage target (run alone afterwards this time)
while true; do
  left=0
  for name in abl_kpn_t_offset abl_dlkpn_t_plain abl_dlkpn_t_nostage; do
    if [ -f runs/$name/checkpoints/ckpt_00000500.pt ]; then pkill -f "runs/$name " ; else left=1; fi
  done
  [ $left = 0 ] && break
  sleep 20
done
