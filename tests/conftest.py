"""Shared fixtures: every device test runs on cpu, and on cuda when there is one."""

import pytest
import torch

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


@pytest.fixture(params=DEVICES)
def device(request) -> torch.device:
    return torch.device(request.param)


@pytest.fixture(params=[torch.float32, torch.float64], ids=["float32", "float64"])
def dtype(request) -> torch.dtype:
    return request.param


def pytest_addoption(parser):
    parser.addoption(
        "--slow", action="store_true", help="also run the slow tests (subprocesses, DDP, kills)"
    )


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: subprocess/integration tests (run with --slow)")
    try:  # the fuzz suite (tests/test_fuzz.py): a few examples, more with --slow
        from hypothesis import settings
    except ImportError:
        return
    settings.register_profile("quick", max_examples=15, deadline=None, print_blob=True)
    settings.register_profile("slow", max_examples=40, deadline=None, print_blob=True)
    settings.load_profile("slow" if config.getoption("--slow") else "quick")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--slow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --slow (CI does)")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
