"""Crash-safe writes: a failed write leaves the previous file intact."""

import json

import pytest

from train.atomic_io import atomic_open, atomic_write_json, atomic_write_text, atomic_write_with


def test_replaces_content(tmp_path):
    p = tmp_path / "a.txt"
    atomic_write_text(p, "one")
    atomic_write_text(p, "two")
    assert p.read_text() == "two"
    assert [q.name for q in tmp_path.iterdir()] == ["a.txt"]


def test_failed_write_keeps_previous_file(tmp_path):
    p = tmp_path / "a.json"
    atomic_write_json(p, {"ok": 1})
    with pytest.raises(RuntimeError), atomic_open(p) as f:
        f.write('{"trunc')
        raise RuntimeError("disk full")
    assert json.loads(p.read_text()) == {"ok": 1}
    assert [q.name for q in tmp_path.iterdir()] == ["a.json"]


def test_serialisation_error_writes_nothing(tmp_path):
    p = tmp_path / "a.json"
    atomic_write_json(p, [1])
    with pytest.raises(ValueError):
        atomic_write_json(p, [float("nan")], allow_nan=False)
    assert json.loads(p.read_text()) == [1]


def test_writer_callback_and_bad_mode(tmp_path):
    p = tmp_path / "b.bin"
    atomic_write_with(p, lambda f: f.write(b"\x00\x01"))
    assert p.read_bytes() == b"\x00\x01"
    with pytest.raises(ValueError, match="mode"), atomic_open(p, "a"):
        pass
