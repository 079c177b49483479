"""``quadctl simulate`` writes every file atomically into ``--out``, never through a link."""

from __future__ import annotations

import os

from quadctl.cli import main
from quadctl.cli.simulate import SIMULATE_FILES

WRITTEN = SIMULATE_FILES  # a position run with --mcap writes every one of them


def test_links_planted_in_out_are_replaced_not_written_through(tmp_path, capsys):
    outside = tmp_path / "outside"
    outside.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    for name in WRITTEN:
        (outside / name).write_text("precious")
        os.symlink(outside / name, out / name)
    argv = ["simulate", "--scenario", "hover", "--duration", "0.2", "--mcap", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    for name in WRITTEN:
        assert (outside / name).read_text() == "precious", name  # the target is untouched
        assert not (out / name).is_symlink() and (out / name).stat().st_size > 0, name
    assert sorted(p.name for p in outside.iterdir()) == sorted(WRITTEN)
    leftovers = [p.name for p in out.iterdir() if p.name.endswith(".tmp")]
    assert leftovers == []  # no temporary file left behind
    written = capsys.readouterr().out.splitlines()[-1]
    assert all(name in written for name in WRITTEN)  # the run says it wrote each of them
