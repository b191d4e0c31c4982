#!/usr/bin/env bash
# Round 2 of the shipped weights: both restorers fine-tuned from their 2000-step runs
# (train_shipped.sh) for 1200 more steps on larger crops (128x416, closer to the 188x621
# evaluation size), same data and rain, fresh cosine schedule from lr 2e-4. One core each.
cd "$(dirname "$0")/../.."
common="--crop 128x416 --batch 4 --lr 2e-4 --steps 1200 --rain mixed --data 3*scenes+deadleaves --clean-fraction 0.2 --eval-every 250 --ckpt-every 250 --keep 20 --resume auto"
run() { name=$1; shift; OMP_NUM_THREADS=1 nohup python examples/train_restorer.py --out runs/$name $common "$@" > runs/$name.txt 2>&1 & }
run ft_dlkpn_t --model dlkpn_t --stage-targets --init runs/ship_dlkpn_t/checkpoints/ckpt_00002000.pt
run ft_kpn_t --model kpn_t --init runs/ship_kpn_t/checkpoints/ckpt_00002000.pt
