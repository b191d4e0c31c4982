"""Training machinery: registry, atomic checkpoints, RNG capture, resumable step loader."""

import random

import pytest
import torch
from torch import nn

from kpn.engine import (
    CheckpointError,
    Distributed,
    Registry,
    StepLoader,
    capture_rng,
    latest_checkpoint,
    load_checkpoint,
    restore_rng,
    restore_training,
    save_checkpoint,
    training_state,
)


def test_registry_create_list_and_errors():
    models = Registry("toy")
    models.register("lin")(lambda width=2: nn.Linear(width, width))
    model = models.create("lin", width=3)
    assert (
        models.names() == ["lin"]
        and model.registry_name == "lin"
        and model.registry_kwargs == {"width": 3}
    )
    with pytest.raises(ValueError, match="known: \\['lin'\\]"):
        models.create("conv")
    with pytest.raises(ValueError, match="already registered"):
        models.register("lin")(nn.Identity)


def test_checkpoints_are_atomic_keep_the_last_k_and_skip_corrupt(tmp_path):
    for step in range(1, 6):
        save_checkpoint(tmp_path, {"step": step, "w": torch.full((2,), float(step))}, keep=3)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [
        "ckpt_00000003.pt",
        "ckpt_00000004.pt",
        "ckpt_00000005.pt",
    ]  # no temp files left
    assert latest_checkpoint(tmp_path).name == "ckpt_00000005.pt"
    (tmp_path / "ckpt_00000005.pt").write_bytes(b"half a file")  # a crash mid-write of a copy
    with pytest.warns(UserWarning, match="skipping an unreadable checkpoint"):
        assert latest_checkpoint(tmp_path).name == "ckpt_00000004.pt"
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_checkpoint(tmp_path / "ckpt_00000005.pt")
    assert float(load_checkpoint(tmp_path / "ckpt_00000004.pt")["w"][0]) == 4.0


def test_a_crash_between_write_and_rename_leaves_the_previous_checkpoints(tmp_path, monkeypatch):
    """The save is atomic: killed after the bytes are written but before the rename, nothing
    named ``ckpt_*.pt`` is half-written, the old checkpoints are all kept, resume finds them."""
    import kpn.engine.checkpoint as checkpoint

    for step in (1, 2):
        save_checkpoint(tmp_path, {"step": step, "w": torch.full((2,), float(step))}, keep=2)

    def crash(src, dst):
        raise OSError("killed between write and rename")

    monkeypatch.setattr(checkpoint.os, "replace", crash)
    with pytest.raises(OSError, match="killed"):
        save_checkpoint(tmp_path, {"step": 3, "w": torch.zeros(2)}, keep=2)
    assert sorted(p.name for p in tmp_path.glob("ckpt_*.pt")) == [
        "ckpt_00000001.pt",
        "ckpt_00000002.pt",
    ]
    assert latest_checkpoint(tmp_path).name == "ckpt_00000002.pt"
    assert float(load_checkpoint(tmp_path / "ckpt_00000002.pt")["w"][0]) == 2.0


def test_rng_capture_and_restore(tmp_path):
    save_checkpoint(tmp_path, {"step": 0, "rng": capture_rng()})
    expected = (random.random(), torch.rand(3))
    restore_rng(load_checkpoint(tmp_path / "ckpt_00000000.pt")["rng"])  # through weights_only
    again = (random.random(), torch.rand(3))
    assert expected[0] == again[0] and torch.equal(expected[1], again[1])


def test_resume_restores_each_ranks_rng_and_warns_on_another_world_size():
    model = nn.Linear(2, 2)
    optimizer = torch.optim.SGD(model.parameters(), lr=0.1)
    scheduler = torch.optim.lr_scheduler.StepLR(optimizer, 1)
    ranks = []
    for seed in (1, 2):  # two ranks' RNG states, as DDP's save gathers them
        torch.manual_seed(seed)
        ranks.append(capture_rng())
    state = training_state(model, optimizer, scheduler, 7, {}, rng_ranks=ranks)
    expected = [None, None]
    for rank, seed in enumerate((1, 2)):
        torch.manual_seed(seed)
        expected[rank] = torch.rand(3)
    for rank in (0, 1):
        assert restore_training(state, model, optimizer, scheduler, 0, rank, world_size=2) == 7
        assert torch.equal(torch.rand(3), expected[rank])
    with pytest.warns(UserWarning, match="holds the RNG of 2 rank"):
        restore_training(state, model, optimizer, scheduler, 0, 1, world_size=3)


class Numbers(torch.utils.data.Dataset):
    def __len__(self):
        return 10

    def __getitem__(self, index):
        return torch.tensor(index), torch.rand(())  # the random part checks worker seeding


def test_step_loader_resumes_at_the_exact_batch():
    single = Distributed(0, 1, 0, torch.device("cpu"))
    loader = StepLoader(Numbers(), batch=3, seed=5, dist=single, workers=0)
    run = [loader.get(step) for step in range(7)]  # crosses an epoch boundary (3 batches each)
    resumed = StepLoader(Numbers(), batch=3, seed=5, dist=single, workers=0)
    for step in range(4, 7):
        index, noise = resumed.get(step)
        assert torch.equal(index, run[step][0]) and torch.equal(noise, run[step][1])
    first_epoch = torch.cat([run[s][0] for s in range(3)]).tolist()
    assert len(set(first_epoch)) == 9  # an epoch never repeats an item


def test_step_loader_honours_any_step_order():
    single = Distributed(0, 1, 0, torch.device("cpu"))
    reference = StepLoader(Numbers(), batch=3, seed=5, dist=single, workers=0)
    expected = [reference.get(step) for step in range(7)]
    loader = StepLoader(Numbers(), batch=3, seed=5, dist=single, workers=0)
    for step in (0, 2, 2, 1, 6, 4):  # jumps forward, repeats, goes back, crosses epochs
        index, noise = loader.get(step)
        assert torch.equal(index, expected[step][0]) and torch.equal(noise, expected[step][1])


def test_step_loader_shards_ranks():
    ranks = [
        StepLoader(Numbers(), 2, 0, Distributed(r, 2, r, torch.device("cpu")), 0) for r in range(2)
    ]
    first, second = (loader.get(0)[0].tolist() for loader in ranks)
    assert not set(first) & set(second)


def test_rotation_counts_only_real_checkpoints(tmp_path):
    from kpn.engine import latest_checkpoint, save_checkpoint

    (tmp_path / "ckpt_99999999.pt").write_bytes(b"not a checkpoint")  # a stray, newest by name
    for step in (1, 2, 3):
        save_checkpoint(tmp_path, {"step": step, "model": "kpn_t"}, keep=1)
    names = sorted(p.name for p in tmp_path.glob("ckpt_*.pt"))
    assert names == ["ckpt_00000003.pt", "ckpt_99999999.pt"]  # the stray: neither kept nor lost
    with pytest.warns(UserWarning, match="unreadable"):
        assert latest_checkpoint(tmp_path).name == "ckpt_00000003.pt"


def test_flipped_bytes_inside_a_tensor_fail_the_checksum_and_resume_falls_back(tmp_path):
    from kpn.engine.checkpoint import resume_state

    folder = tmp_path / "checkpoints"
    for step in (1, 2):
        save_checkpoint(folder, {"step": step, "w": torch.arange(4096.0) * step}, keep=3)
    newest = folder / "ckpt_00000002.pt"
    data = bytearray(newest.read_bytes())
    payload = bytes(torch.arange(4096.0).mul(2)[1000:1016].numpy().tobytes())
    at = data.find(payload)  # inside the tensor's bytes: the archive stays readable
    assert at > 0
    data[at : at + 64] = bytes(64)
    newest.write_bytes(bytes(data))
    load_checkpoint(newest, mmap=True)  # the structure is whole
    with pytest.raises(CheckpointError, match="fail their checksum"):
        load_checkpoint(newest)
    with pytest.warns(UserWarning, match="skipping an unreadable checkpoint"):
        assert resume_state("auto", tmp_path, torch.device("cpu"))["step"] == 1


def test_checkpoints_and_cards_with_non_finite_weights_are_refused(tmp_path):
    import kpn
    from kpn.engine import CheckpointError
    from kpn.engine.checkpoint import save_checkpoint

    state = kpn.create_model("kpn_t").state_dict()
    first = next(iter(state))
    state[first] = torch.full_like(state[first], float("nan"))  # a diverged run, saved faithfully
    path = save_checkpoint(tmp_path, {"model": "kpn_t", "state_dict": state, "step": 1})
    with pytest.raises(CheckpointError, match="non-finite weights"):
        kpn.load_restorer(path)


def test_a_nan_gate_logit_is_refused_and_a_folder_source_skips_dangling_links(tmp_path):
    import warnings

    from kornia.io import write_image

    import kpn
    from kpn.data.sources import ImageFolderCrops

    model = kpn.create_model("dlkpn_t").eval()
    with pytest.raises(ValueError, match="gate_logit: expected finite"):
        model(torch.rand(1, 3, 32, 32), gate_logit=torch.tensor([float("nan")]))
    write_image(tmp_path / "a.png", torch.zeros(3, 32, 32, dtype=torch.uint8))
    (tmp_path / "gone.png").symlink_to(tmp_path / "missing.png")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        crops = ImageFolderCrops(tmp_path, (16, 16))
    assert len(crops) == 1 and crops[0].shape == (3, 16, 16)
    assert any("dangling" in str(w.message) for w in caught)
