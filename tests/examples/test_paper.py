"""The reproduction pipeline end to end, shrunk to two steps per run."""

import json

from paper.report import report
from paper.reproduce import (
    ReproduceConfig,
    ShippedDepth,
    ShippedRestorer,
    evaluate_all,
    plan,
    train_all,
)


def shrink(runs, steps, **overrides):
    """Every trained run: ``steps`` steps, 32 x 96 images, evaluated and saved once."""
    for run in runs.values():
        if isinstance(run, ShippedRestorer | ShippedDepth):
            continue
        run.steps, run.eval_every, run.ckpt_every, run.eval_size = steps, steps, steps, 2
        setattr(run, "crop" if hasattr(run, "crop") else "size", (32, 96))
        for name, value in overrides.items():
            setattr(run, name, value)


def test_reproduce_writes_tables_with_intervals_figures_and_report(tmp_path):
    # timing is left to the real run: the baselines at 1238 x 374 are slow on a CPU
    config = ReproduceConfig(
        out=str(tmp_path), quick=True, device="cpu", time_restorers=False, eval_images=6, seeds=2
    )
    runs = plan(config)
    shipped = {"lapdepth_clean", "lapdepth_rain", "lapdepth_depth_fog", "kpndepth_s", "kpndepth_d"}
    trained = {f"kpndepth_d_{kind}_s{k}" for kind in ("joint", "control") for k in (0, 1)}
    assert (
        set(runs) == {"kpn", "dlkpn", "baseline_prn_r", "baseline_drsformer_t"} | shipped | trained
    )
    assert all(isinstance(runs[n], ShippedDepth) for n in shipped)
    assert runs["kpn"] == ShippedRestorer("kpn_t") and runs["dlkpn"] == ShippedRestorer("dlkpn_t")
    joint, control = runs["kpndepth_d_joint_s1"], runs["kpndepth_d_control_s1"]
    assert joint.finetune_restorer and not control.finetune_restorer
    assert joint.init == control.init == "pretrained:dlkpn" and joint.seed == control.seed == 1
    assert joint.steps == control.steps and joint.lr == control.lr
    shrink(runs, steps=2)
    train_all(runs)
    results = evaluate_all(config, runs)
    assert [r["method"].split(" [")[0] for r in results["table1"]][:2] == ["rainy input", "PRN_r"]
    table2 = results["table2"]
    assert len(table2) == 10 and [r["seeds"] for r in table2[7:9]] == [2, 2]
    for row in table2:
        low, high = row["abs_rel_ci"]
        assert low <= row["abs_rel"] <= high and "rmse_ci" in row and "a1_ci" in row
    assert all("fog_abs_rel_ci" in r for r in table2[:-1]) and "fog_abs_rel" not in table2[-1]
    assert len(results["questions"]) == 9
    verdicts = {q["verdict"] for q in results["questions"]}
    assert verdicts <= {"A beats B", "B beats A", "not distinguishable here"}
    path = report(config, runs, results, "python examples/reproduce_paper.py --quick")
    text = path.read_text()
    assert "KPNDepth(D)" in text and "(paper)" in text and "What we found" in text
    assert "joint fine-tuning vs the same steps" in text.lower()
    for figure in ("restoration.png", "depth_maps.png"):
        assert (tmp_path / figure).stat().st_size > 0
    assert json.loads((tmp_path / "results.json").read_text())["table2"][0]["abs_rel"] > 0
    train_all(runs)  # a rerun resumes finished runs: nothing left to train, nothing breaks


def test_reproduce_on_a_kitti_layout(tmp_path):
    from tests.depth.test_kitti import make_tree

    raw, gt, split = make_tree(tmp_path / "kitti", samples=8)
    config = ReproduceConfig(
        out=str(tmp_path / "out"),
        quick=True,
        device="cpu",
        kitti_raw=str(raw),
        kitti_gt=str(gt),
        split=str(split),
        eval_split=str(split),
        eval_images=2,
        time_restorers=False,
    )
    runs = plan(config)
    assert runs["lapdepth_clean"].data == "kitti" and runs["kpn"].data == f"folder:{raw}"
    assert "lapdepth_depth_fog" not in runs  # sparse LiDAR depth: no depth-guided fog
    keep = ("kpn", "dlkpn", "lapdepth_clean", "lapdepth_rain")  # the rest is covered above
    runs = {k: v for k, v in runs.items() if k in keep}
    shrink(runs, steps=1, workers=0, batch=2)
    train_all(runs)
    results = evaluate_all(config, runs)
    assert len(results["table2"]) == 5
    assert "KITTI" in report(config, runs, results, "kitti smoke").read_text()
