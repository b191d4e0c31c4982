"""Round 5's exposure experiment: is the per-image brightness error the exposure ambiguity?

dlkpn_t, 600 steps from the shipped 5400-step weights with round 5's control recipe
(``ablation_round5.sh``'s runs/r5c_dlkpn_t), except that the training scenes all have camera
exposure 1 and the clean images are not colour-jittered: a dark frame is then always RCFLane's
darkening. Evaluate against the control on held-out scenes of both kinds
(``kpn/weights/evaluate_round5.sh``). Run from the repository root:

    OMP_NUM_THREADS=2 python kpn/weights/ablation_exposure.py > runs/r5e_dlkpn_t.txt 2>&1
"""

from functools import partial

from depth.data import LaneScenes
from kpn.train import RestorerTrainConfig, train


def main() -> None:
    """Train the one-exposure variant (a script: importing this module runs nothing)."""
    config = RestorerTrainConfig(
        model="dlkpn_t",
        stage_targets=True,
        crop=(160, 512),
        batch=4,
        lr=1e-4,
        rain="mixed",
        data="3*scenes+deadleaves",
        clean_fraction=0.3,
        color_jitter=0.0,
        steps=600,
        eval_every=200,
        ckpt_every=100,
        keep=20,
        resume="auto",
        init="runs/r4_dlkpn_t/checkpoints/ckpt_00000800.pt",
        out="runs/r5e_dlkpn_t",
    )
    train(config, scene_factory={"scenes": partial(LaneScenes, exposure=(1.0, 1.0))})


if __name__ == "__main__":
    main()
