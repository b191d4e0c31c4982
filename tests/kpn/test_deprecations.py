"""Names that moved keep working for one release, with a DeprecationWarning naming the new one."""

import importlib

import pytest

MOVED = [
    ("kpn.evaluation", "load_restorer", "kpn.zoo"),
    ("kpn.evaluation", "ms_per_image", "kpn.timing"),
    ("kpn.evaluation", "best_ms", "kpn.timing"),
    ("kpn.evaluation", "format_table", "kpn.tables"),
    ("kpn.pretrained", "export", "kpn.shipping"),
    ("kpn.engine", "channels_last_on_cpu", "kpn.blocks"),
    ("kpn.models", "pad_to_multiple", "kpn.blocks"),
    ("kpn.models", "KernelUNet", "kpn.blocks"),
]


@pytest.mark.parametrize(("old", "name", "new"), MOVED)
def test_a_moved_name_warns_and_is_the_new_object(old, name, new):
    with pytest.warns(DeprecationWarning, match=f"{new}.{name}"):
        value = getattr(importlib.import_module(old), name)
    assert value is getattr(importlib.import_module(new), name)


def test_an_unknown_name_is_still_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        importlib.import_module("kpn.evaluation").nope  # noqa: B018
