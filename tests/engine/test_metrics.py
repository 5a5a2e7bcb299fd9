"""Metrics against hand computation on synthetic data."""

import math

import numpy as np
import pytest

from engine import metrics


def test_reference_metrics_by_hand() -> None:
    # two frames of four particles (centres, m above the waterline); z_max(0) = -0.3
    z = np.array([[-0.3, -0.3, -0.3, -0.3], [1.7, -0.3, -2.3, -0.8]])
    assert metrics.z_max(z).tolist() == [-0.3, 1.7]
    assert metrics.z_min(z).tolist() == [-0.3, -2.3]
    assert metrics.sum_abs_dz(z, -0.3) == pytest.approx([0.0, 2.0 + 0.0 + 2.0 + 0.5])


def test_broken_count_over_time() -> None:
    assert metrics.broken_count([30, 10, 20], [0, 10, 15, 30, 99]).tolist() == [0, 1, 1, 3, 3]


def test_fragments_of_a_chain_cut_twice() -> None:
    pairs = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5]])
    n, labels = metrics.fragments(7, pairs, [True, False, True, True, False])
    # {0,1} {2,3,4} {5} and the unbonded particle 6
    assert n == 4
    assert labels[0] == labels[1] != labels[2] == labels[3] == labels[4] != labels[5] != labels[6]
    assert metrics.fragment_sizes(labels).tolist() == [3, 2, 1, 1]


def test_pile_height_only_near_the_cone() -> None:
    p = np.array([[0.0, 8.0, 3.0], [20.0, 0.0, 9.0], [5.0, 5.0, 1.0]])
    # cone at the origin, waterline radius 7, zone 2: within 9 m horizontally
    assert metrics.pile_height(p, 0.5, (0.0, 0.0), 7.0, 2.0) == pytest.approx(3.5)


def test_rubble_volume_counts_displaced_particles() -> None:
    z0 = np.zeros(4)
    z = np.array([0.2, -0.6, 1.0, 0.0])
    assert metrics.rubble_volume(z, z0, 1.0) == pytest.approx(2 * math.pi / 6)
