"""Every console-script subcommand ends in one line on a mistake: exit 2 (bad input) or 1."""

import pytest

from kpn.cli import main as kpn_main
from rainaug.cli import main as rainaug_main

MISTAKES = {
    "rainaug synth": (rainaug_main, ["synth", "{missing}", "{tmp}/out"]),
    "rainaug preview": (rainaug_main, ["preview", "{missing}.png", "{tmp}/p.png"]),
    "kpn derain": (kpn_main, ["derain", "{missing}", "{tmp}/out"]),
    "kpn evaluate": (kpn_main, ["evaluate", "{missing}"]),
    "kpn export": (kpn_main, ["export", "{tmp}/m.onnx", "--checkpoint", "{missing}.pt"]),
    "kpn export out": (kpn_main, ["export", "{missing}/m.onnx", "--model", "kpn_t"]),
    "kpn derain --batch 0": (kpn_main, ["derain", "{tmp}", "{tmp}/out", "--batch", "0"]),
    "kpn evaluate --device bogus": (kpn_main, ["evaluate", "{tmp}", "--device", "bogus"]),
}


def filled(argv, tmp_path):
    return [a.format(missing=tmp_path / "missing", tmp=tmp_path) for a in argv]


@pytest.mark.parametrize("name", sorted(MISTAKES))
def test_a_bad_input_is_one_line_and_exit_2(name, tmp_path, capsys):
    main, argv = MISTAKES[name]
    assert main(filled(argv, tmp_path)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(" ".join(name.split()[:2]))
    flag = name.split()[2:3]  # the flag at fault is named
    assert not flag or flag[0] in err


@pytest.mark.parametrize("name", sorted(MISTAKES))
def test_debug_shows_the_exception(name, tmp_path):
    main, argv = MISTAKES[name]
    with pytest.raises(Exception):  # noqa: B017 - whatever the command raised, unchanged
        main(["--debug", *filled(argv, tmp_path)])


def test_an_unexpected_failure_is_one_line_and_exit_1(tmp_path, capsys, monkeypatch):
    import kpn.cli

    def broken(args):
        raise RuntimeError("out of memory\nwhile restoring")

    monkeypatch.setattr(kpn.cli, "evaluate", broken)
    assert kpn_main(["evaluate", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == "kpn evaluate: RuntimeError: out of memory while restoring (--debug: traceback)"
