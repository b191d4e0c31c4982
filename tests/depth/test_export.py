import json

import numpy as np
import pytest
import torch

import kpn
from depth.export import main
from depth.models import create_model

pytest.importorskip("onnxscript", reason="the [export] extra")
ort = pytest.importorskip("onnxruntime", reason="the [export] extra")


def _depth_checkpoint(tmp_path):
    torch.manual_seed(0)
    model = create_model("lapdepth_r18")
    path = tmp_path / "depth.pt"
    torch.save({"model": "lapdepth_r18", "state_dict": model.state_dict()}, path)
    return model.eval(), path


def test_pipeline_export_runs_restorer_and_depth_in_one_graph(tmp_path, capsys):
    depth_model, checkpoint = _depth_checkpoint(tmp_path)
    out = tmp_path / "kpndepth.onnx"
    argv = [str(out), "--checkpoint", str(checkpoint), "--restorer", "pretrained:dlkpn_t"]
    assert main([*argv, "--mode", "single", "--height", "32", "--width", "64"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["checked"]
    restorer = kpn.create_model("dlkpn_t", pretrained=True)
    x = torch.rand(1, 3, 32, 64)
    got = ort.InferenceSession(str(out)).run(None, {"image": x.numpy()})[0]
    with torch.no_grad():
        expected = depth_model(restorer(x, mode="single"))
    assert got.shape == (1, 1, 32, 64)
    np.testing.assert_allclose(got, expected.numpy(), atol=1e-3)  # metres, up to 80


def test_mode_without_a_dlkpn_is_refused(tmp_path, capsys):
    argv = [str(tmp_path / "x.onnx"), "--restorer", "pretrained:kpn_t", "--mode", "full"]
    assert main(argv) == 2
    assert "--mode" in capsys.readouterr().err


def test_a_restorer_checkpoint_as_depth_checkpoint_is_refused(tmp_path, capsys):
    path = tmp_path / "restorer.pt"
    torch.save({"model": "kpn_t", "state_dict": {}}, path)
    assert main([str(tmp_path / "x.onnx"), "--checkpoint", str(path)]) == 2
    assert "checkpoint" in capsys.readouterr().err
