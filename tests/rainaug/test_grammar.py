"""The one rain grammar (`rainaug.grammar`): specs parsed once, for every trainer and command."""

import pytest
import torch

from rainaug import PhotoshopRainAug, PhysicalRainAug, RCFLaneAug, parse_rain
from rainaug.grammar import Rain, rain_names


@pytest.mark.parametrize(
    ("spec", "terms"),
    [
        ("rainkitti", [("rainkitti", 1, "rcflane", None)]),
        ("mixed", [("mixed", 1, "rcflane", None)]),
        (
            "2*photoshop_heavy + photoshop_light",
            [("photoshop_heavy", 2, "photoshop", None), ("photoshop_light", 1, "photoshop", None)],
        ),
        ("physical:25", [("physical:25", 1, "physical", (25.0, 25.0))]),
        ("physical:10-50", [("physical:10-50", 1, "physical", (10.0, 50.0))]),
        ("physical:heavy", [("physical:heavy", 1, "physical", (10.0, 50.0))]),
        (
            "3*light+physical:2.5",
            [("light", 3, "rcflane", None), ("physical:2.5", 1, "physical", (2.5, 2.5))],
        ),
    ],
)
def test_specs_users_type(spec, terms):
    parsed = parse_rain(spec)
    assert [(t.name, t.weight, t.kind, t.rain_rate) for t in parsed.terms] == terms
    assert parsed.needs_depth == any(kind == "physical" for _, _, kind, _ in terms)


@pytest.mark.parametrize(
    ("spec", "kwargs", "match"),
    [
        ("drizzle", {}, "rain: expected names from"),
        ("0*light", {}, r"N >= 1"),
        ("x*light", {}, r"N\*NAME"),
        ("", {}, "rain: expected a rain spec"),
        ("physical:-5", {}, "rain_rate"),
        ("physical:50-10", {}, "rain_rate"),
        ("physical:drizzle", {}, "rain_rate: expected mm/h or a class"),
        ("physical:25", {"kinds": ("rcflane", "photoshop")}, "rain: expected names from"),
        ("photoshop_heavy", {"kinds": ("rcflane", "physical")}, "photoshop_heavy"),
        ("light+heavy", {"single": True}, "expected one rain here"),
    ],
)
def test_bad_specs_are_refused_by_name(spec, kwargs, match):
    with pytest.raises(ValueError, match=match):
        parse_rain(spec, **kwargs)


def test_each_term_is_its_own_augmentation():
    kinds = [type(t.augmentation()) for t in parse_rain("light+photoshop_light+physical:5").terms]
    assert kinds == [RCFLaneAug, PhotoshopRainAug, PhysicalRainAug]
    assert rain_names(("physical",)) == [
        "physical:RATE",
        "physical-wet:RATE",
        "physical-lens:RATE",
        "physical-night:RATE",
    ]


def test_a_spec_shares_the_batch_by_its_weights():
    spec = parse_rain("3*none+photoshop_heavy")
    assert spec.shares(8) == [6, 2]
    with pytest.raises(ValueError, match="batch: expected a multiple of the 4"):
        spec.shares(6)
    torch.manual_seed(0)
    clean = torch.rand(8, 3, 24, 40)
    rainy = spec.augmentation()(clean)
    changed = (rainy - clean).abs().flatten(1).amax(1) > 0
    assert int(changed.sum()) == 2  # "none" leaves its six alone, the Photoshop rain rains two


def test_physical_terms_need_depth_and_get_it():
    rain = parse_rain("physical:50+light").augmentation()
    assert isinstance(rain, Rain)
    with pytest.raises(ValueError, match="depth: the rain 'physical:50\\+light' is physical"):
        rain(torch.rand(2, 3, 24, 40))
    out = rain(torch.rand(2, 3, 24, 40), depth=torch.full((2, 1, 24, 40), 6.0))
    assert out.shape == (2, 3, 24, 40)


def test_the_trainers_and_synth_read_the_same_grammar():
    import argparse

    from depth.train import physical_rate
    from kpn.data.rain import parse_rain as restorer_rain
    from rainaug.cli import build_parser

    assert physical_rate("physical:10-50") == parse_rain("physical:10-50").terms[0].rain_rate
    assert restorer_rain("2*mixed+photoshop_heavy") == [("mixed", 2), ("photoshop_heavy", 1)]
    with pytest.raises(ValueError, match="rain: expected names from"):
        restorer_rain("physical:25")  # the restorer trainer has no depth
    with pytest.raises(ValueError, match="expected one rain here"):
        physical_rate("light+heavy")
    args = build_parser().parse_args(["synth", "a", "b", "--rain-rate", "10-50"])
    assert args.rain_rate == (10.0, 50.0)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["synth", "a", "b", "--rain-rate", "drizzle"])
    assert isinstance(build_parser(), argparse.ArgumentParser)


def test_physical_rain_on_a_wet_road_is_a_spec():
    from rainaug.grammar import WET_ROAD, parse_rain

    (term,) = parse_rain("physical-wet:10-50").terms
    assert term.kind == "physical" and term.wet and term.rain_rate == (10.0, 50.0)
    aug = term.augmentation()
    assert aug.ranges["wetness"] == WET_ROAD["wetness"]
    assert not parse_rain("physical:25").terms[0].wet
    assert parse_rain("physical:25").terms[0].augmentation().ranges["wetness"] == (0.0, 0.0)


def test_lens_water_and_night_are_specs_of_every_cue():
    from rainaug import RainyConditions
    from rainaug.grammar import parse_rain

    lens, night = (parse_rain(f"physical-{name}:25").terms[0] for name in ("lens", "night"))
    assert (lens.light, night.light) == ("day", "night") and lens.wet and night.wet
    aug = night.augmentation()
    assert isinstance(aug, RainyConditions) and aug.lens is not None and aug.light.gain > 1
    img, depth = torch.rand(2, 3, 48, 160), torch.full((2, 1, 48, 160), 20.0)
    rained = parse_rain("physical-night:25").augmentation()(img, depth=depth)
    assert rained.shape == img.shape and rained.mean() < 0.5 * img.mean()  # night is dark
    with pytest.raises(ValueError, match="p: physical-lens:25 rains every sample"):
        lens.augmentation(p=0.5)
