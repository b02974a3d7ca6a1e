"""The host lattice type: its lengths are computed once and cannot be changed through the array it returns."""

import dataclasses
import pickle

import numpy as np
import pytest

from warp_lattice.lattice import Lattice


def test_the_lengths_are_computed_once_and_read_only():
    rng = np.random.default_rng(3)
    x = rng.random((50, 3)) * 10.0
    e = np.array([(i, j) for i in range(50) for j in range(i + 1, 50) if (i * 7 + j) % 11 == 0], dtype=np.int32)
    lat = Lattice(x, e)
    want = np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1)
    first = lat.lengths()
    assert np.array_equal(first, want) and lat.lengths() is first
    with pytest.raises(ValueError):
        first[0] = 0.0
    moved = dataclasses.replace(lat, positions=x * 2.0)  # a new lattice measures its own
    assert np.array_equal(moved.lengths(), 2.0 * want) and np.array_equal(lat.lengths(), want)
    again = pickle.loads(pickle.dumps(lat))
    assert np.array_equal(again.lengths(), want) and not again.lengths().flags.writeable
    assert len(Lattice(x, np.zeros((0, 2), np.int32)).lengths()) == 0
