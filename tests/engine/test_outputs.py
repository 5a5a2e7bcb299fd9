"""Readers of the run's text files: numbers come back exactly as written, words as words."""

from pathlib import Path

import numpy as np
import pytest

from engine import outputs


def test_numeric_table_reads_every_column_exactly(tmp_path: Path) -> None:
    values = np.random.default_rng(1).normal(size=(50, 3)) * 1e5
    lines = ["# a comment", "step x y"] + [
        f"{i} {float(a)!r} {float(b)!r}" for i, (a, b, _) in enumerate(values)
    ]
    (tmp_path / "t.txt").write_text("\n".join(lines) + "\n")
    table = outputs.read_table(tmp_path / "t.txt")
    assert list(table) == ["step", "x", "y"]
    np.testing.assert_array_equal(table["step"], np.arange(50.0))
    np.testing.assert_array_equal(table["x"], values[:, 0])  # repr round-trips: bit for bit
    np.testing.assert_array_equal(table["y"], values[:, 1])


def test_table_with_a_word_column_keeps_the_words(tmp_path: Path) -> None:
    (tmp_path / "b.txt").write_text("step time criterion sigma\n10 0.1 sigma 9e4\n12 0.12 tau 1e3\n")
    table = outputs.read_table(tmp_path / "b.txt")
    assert table["criterion"] == ["sigma", "tau"]
    np.testing.assert_array_equal(table["sigma"], [9e4, 1e3])


def test_table_with_a_header_only_is_empty_columns(tmp_path: Path) -> None:
    (tmp_path / "e.txt").write_text("step time\n")
    table = outputs.read_table(tmp_path / "e.txt")
    assert table["step"].shape == (0,) and table["time"].shape == (0,)


def test_dump_frame_with_a_short_row_is_an_error(tmp_path: Path) -> None:
    head = "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
    (tmp_path / "d.txt").write_text(head + "ITEM: ATOMS id x\n1 0.5\n2\n")
    with pytest.raises(ValueError):
        outputs.read_dump(tmp_path / "d.txt")
    (tmp_path / "ok.txt").write_text(head + "ITEM: ATOMS id x\n1 0.5\n2 0.25\n")
    (frame,) = outputs.read_dump(tmp_path / "ok.txt")
    assert frame.step == 5
    np.testing.assert_array_equal(frame["x"], [0.5, 0.25])
