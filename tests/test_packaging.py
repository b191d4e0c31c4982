"""The wheel holds the three packages' modules and their shipped weights, nothing else."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("rainaug", "kpn", "depth")


@pytest.fixture(scope="module")
def wheel_names(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation"]
    subprocess.run([*command, "-q", "-w", str(out), str(ROOT)], check=True, timeout=300)
    (wheel,) = out.glob("kpndepth-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        return archive.namelist()


def test_the_wheel_holds_only_package_modules_and_shipped_weights(wheel_names):
    payload = [n for n in wheel_names if ".dist-info/" not in n]
    assert payload, "an empty wheel"
    for name in payload:
        top, *_, leaf = name.split("/")
        assert top in PACKAGES, name
        is_weights = "/weights/" in name and leaf.endswith((".pt", ".json"))
        assert name.endswith(".py") or is_weights, name
    for path in (p for p in payload if p.endswith(".py")):  # every module is in a real package
        folder = path.rsplit("/", 1)[0]
        assert f"{folder}/__init__.py" in payload, path


def test_the_shipped_weights_are_in_the_wheel(wheel_names):
    shipped = sorted(p.relative_to(ROOT).as_posix() for p in ROOT.glob("*/weights/*.*"))
    assert shipped and set(shipped) <= set(wheel_names)
