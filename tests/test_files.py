"""Atomic writes: no half-written file, no temporary left over, no symlink followed."""

import os
import stat

import pytest

from quadlab.io.writing import OutputError, atomic_path, write_text


def test_write_replaces_and_keeps_usual_mode(tmp_path):
    p = tmp_path / "a.m"
    write_text(p, "one")
    write_text(p, "two")
    assert p.read_text() == "two"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask
    assert os.listdir(tmp_path) == ["a.m"]


def test_symlink_at_target_is_replaced_not_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    link = tmp_path / "policy.m"
    link.symlink_to(victim)
    write_text(link, "policy")
    assert victim.read_text() == "precious"
    assert not link.is_symlink() and link.read_text() == "policy"


def test_planted_tmp_symlink_is_not_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (tmp_path / "policy.m.tmp").symlink_to(victim)
    write_text(tmp_path / "policy.m", "policy")
    assert victim.read_text() == "precious"


@pytest.mark.parametrize("target", ["dir", "missing/x.m", "notadir/x.m"])
def test_bad_targets_are_one_line_errors(tmp_path, target):
    (tmp_path / "dir").mkdir()
    (tmp_path / "notadir").write_text("")
    with pytest.raises(OutputError) as info:
        write_text(tmp_path / target, "x")
    assert "\n" not in str(info.value) and str(tmp_path) in str(info.value)
    assert sorted(os.listdir(tmp_path)) == ["dir", "notadir"]


def test_failure_inside_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic_path(tmp_path / "fig.png") as tmp:
            open(tmp, "wb").write(b"half")
            raise RuntimeError("boom")
    assert os.listdir(tmp_path) == []


def test_unwritable_place(tmp_path):
    with pytest.raises(OutputError):
        write_text("/sys/kernel/quadlab-test.m", "x")
