import json

import numpy as np
import pytest
import torch
from torch import nn

import kpn
from kpn.cli import main as kpn_main
from kpn.export import ExportError, check_onnx, export_onnx

pytest.importorskip("onnxscript", reason="the [export] extra")
ort = pytest.importorskip("onnxruntime", reason="the [export] extra")

SIZE = (32, 48)


def _small(name: str) -> nn.Module:
    torch.manual_seed(0)
    return kpn.create_model(name, widths=(8, 8, 16, 16, 16)).eval()


def test_fixed_size_export_matches_torch_and_has_one_input(tmp_path):
    path = tmp_path / "kpn.onnx"
    report = export_onnx(_small("kpn_t"), path, size=SIZE)
    assert report["checked"] and report["max_abs_error"] <= 1e-4
    session = ort.InferenceSession(str(path))
    assert [i.name for i in session.get_inputs()] == ["image"]
    assert session.get_inputs()[0].shape == [1, 3, *SIZE]


@pytest.mark.parametrize(("gate", "pool"), [(False, "mean"), (True, "max")])  # the shipped pool
def test_dynamic_dlkpn_runs_any_batch_and_size(tmp_path, gate, pool):
    torch.manual_seed(0)
    small = kpn.create_model("dlkpn_t", widths=(8, 8, 16, 16, 16), gate=gate, gate_pool=pool)
    model = small.eval()
    path = tmp_path / "dlkpn.onnx"
    export_onnx(model, path, size=SIZE, dynamic=True)
    x = torch.rand(3, 3, 21, 70)  # not a multiple of 16: the pad must be in the graph
    got = ort.InferenceSession(str(path)).run(None, {"image": x.numpy()})[0]
    with torch.no_grad():
        np.testing.assert_allclose(got, model(x).numpy(), atol=1e-4)


def test_single_mode_graph_differs_from_full(tmp_path):
    model = _small("dlkpn_t")
    model.mode = "single"
    export_onnx(model, tmp_path / "single.onnx", size=SIZE)
    x = torch.rand(1, 3, *SIZE)
    got = ort.InferenceSession(str(tmp_path / "single.onnx")).run(None, {"image": x.numpy()})[0]
    with torch.no_grad():
        np.testing.assert_allclose(got, model(x, mode="single").numpy(), atol=1e-4)


def test_adaptive_mode_is_refused():
    model = _small("dlkpn_t")
    model.mode = "adaptive"
    with pytest.raises(ValueError, match="adaptive"):
        export_onnx(model, "unused.onnx", size=SIZE)


@pytest.mark.parametrize("size", [(8, 48), (32,), (32.0, 48)])
def test_bad_size(size):
    with pytest.raises(ValueError, match="size"):
        export_onnx(_small("kpn_t"), "unused.onnx", size=size)


class _Constant(nn.Module):
    def forward(self, x):
        return x * 0 + 0.5


def test_check_catches_a_graph_that_ignores_its_input(tmp_path):
    with pytest.raises(ExportError, match="does not depend on the input"):
        export_onnx(_Constant(), tmp_path / "constant.onnx", size=SIZE)


def test_check_catches_a_graph_that_disagrees_with_torch(tmp_path):
    path = tmp_path / "kpn.onnx"
    export_onnx(_small("kpn_t"), path, size=SIZE, check=False)
    other = _small("kpn_t")
    with torch.no_grad():
        other.layer.fuse.bias.add_(0.1)
    with pytest.raises(ExportError, match="max abs error"):
        check_onnx(other, path, [(1, *SIZE)])


def test_cli_export_writes_a_checked_graph(tmp_path, capsys):
    out = tmp_path / "kpn_t.onnx"
    argv = ["export", str(out), "--model", "kpn_t", "--height", "32", "--width", "48"]
    assert kpn_main(argv) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["checked"] and out.exists()


def test_cli_export_rejects_a_mode_for_kpn(tmp_path, capsys):
    assert kpn_main(["export", str(tmp_path / "k.onnx"), "--model", "kpn_t", "--mode", "full"]) == 2
    assert "--mode" in capsys.readouterr().err
