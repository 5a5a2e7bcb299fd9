"""Tests for engine.results helpers that work on plain tables (collect itself: test_run.py)."""

from __future__ import annotations

import numpy as np

from engine.results import bond_frame_ratio


def _table(tags: np.ndarray, ratio: np.ndarray) -> dict[str, np.ndarray]:
    return {"tag_a": tags[:, 0].astype(float), "tag_b": tags[:, 1].astype(float), "ratio": ratio}


def test_bond_frame_ratio_in_formed_order_whatever_the_frame_order() -> None:
    tags = np.array([[1, 2], [1, 3], [2, 3], [2, 4], [3, 4]], dtype=np.int64)
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(tags)}
    ratio = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    same = bond_frame_ratio(_table(tags, ratio), tags, index)
    np.testing.assert_array_equal(same, ratio)
    # another row order, one bond missing and one the list does not know
    rows = np.array([4, 0, 2, 1])
    frame = _table(np.vstack([tags[rows], [[7, 8]]]), np.append(ratio[rows], 9.0))
    got = bond_frame_ratio(frame, tags, index)
    np.testing.assert_array_equal(got[[0, 1, 2, 4]], ratio[[0, 1, 2, 4]])
    assert np.isnan(got[3])
