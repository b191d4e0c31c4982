"""The depth zoo: names fix the architecture, shipped tags only fill the weights."""

import pytest
import torch

import depth
from depth.zoo import pretrained_tags, weight_card
from kpn.engine import CheckpointError, model_state, save_checkpoint

TAGS = ("clean", "depth_fog", "dlkpn", "kpn", "rain")


def test_every_shipped_tag_is_there_with_a_card():
    assert sorted(pretrained_tags("lapdepth_r18")) == sorted(TAGS)
    for tag in TAGS:
        card = weight_card("lapdepth_r18", tag)
        assert card["model"] == "lapdepth_r18" and len(card["sha256"]) == 64
        assert card["history"] and "clean_input" in card["metrics"]
        if tag != "clean":  # fine-tuned from the clean weights: their steps count too
            assert card["steps_before"] == weight_card("lapdepth_r18", "clean")["step"]


@pytest.mark.parametrize("pretrained", [True, "dlkpn"])
def test_shipped_weights_fill_the_registered_architecture(pretrained):
    shipped = depth.create_model("lapdepth_r18", pretrained=pretrained)
    fresh = depth.create_model("lapdepth_r18")
    assert list(shipped.state_dict()) == list(fresh.state_dict())
    assert not shipped.training and fresh.training
    name = next(k for k, v in fresh.state_dict().items() if v.is_floating_point() and v.ndim == 4)
    assert not torch.equal(shipped.state_dict()[name], fresh.state_dict()[name])  # weights filled


def test_the_clean_weights_estimate_depth():
    from depth.data import LaneScenes

    images, gt = LaneScenes(4, (96, 320), seed=777).batch(range(4))
    with torch.no_grad():
        metrics = depth.eigen_metrics(
            depth.create_model("lapdepth_r18", pretrained=True)(images), gt
        )
    assert metrics["abs_rel"] < 0.15 and metrics["a1"] > 0.8  # an untrained model: ~0.5 / 0.3


def test_bad_sources_are_named(tmp_path):
    with pytest.raises(ValueError, match=r"no shipped 'lapdepth_r18\.snow' weights"):
        depth.create_model("lapdepth_r18", pretrained="snow")
    with pytest.raises(
        ValueError,
        match=r"no shipped 'lapdepth_r34\.clean' weights; shipped for '[a-z0-9_]+': none",
    ):
        depth.create_model("lapdepth_r34", pretrained=True)
    with pytest.raises(ValueError, match="pretrained, checkpoint"):
        depth.create_model("lapdepth_r18", pretrained=True, checkpoint="x.pt")
    model = depth.create_model("lapdepth_r34")
    path = save_checkpoint(tmp_path, model_state(model) | {"step": 1, "config": {}})
    with pytest.raises(CheckpointError, match="holds 'lapdepth_r34', not 'lapdepth_r18'"):
        depth.create_model("lapdepth_r18", checkpoint=path)
    assert depth.create_model("lapdepth_r34", checkpoint=path).encoder is not None
