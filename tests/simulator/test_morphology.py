"""The compiled grid operations give what scipy.ndimage gives, and a room needs no SciPy."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy import ndimage

from simulator.morphology import label8, squared_distance


@pytest.mark.parametrize("seed", range(6))
def test_squared_distance_is_scipys_exact_distance_squared(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(40):
        h, w = (int(v) for v in rng.integers(1, 70, size=2))
        feature = rng.random((h, w)) < rng.uniform(0.002, 0.9)
        if not feature.any():
            feature[rng.integers(h), rng.integers(w)] = True
        ref = np.rint(np.square(ndimage.distance_transform_edt(~feature))).astype(np.int64)
        assert np.array_equal(squared_distance(feature), ref)


def test_squared_distance_without_a_feature_is_farther_than_any_cell() -> None:
    d = squared_distance(np.zeros((4, 9), bool))
    assert d.min() > 4**2 + 9**2


@pytest.mark.parametrize("seed", range(6))
def test_label8_numbers_components_as_scipy_does(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    for _ in range(40):
        h, w = (int(v) for v in rng.integers(1, 70, size=2))
        mask = rng.random((h, w)) < rng.uniform(0.05, 0.8)
        ref, n_ref = ndimage.label(mask, structure=np.ones((3, 3), bool))
        labels, n = label8(mask)
        assert n == n_ref
        assert np.array_equal(labels, ref)


@pytest.mark.slow
def test_a_room_and_its_geometry_need_no_scipy() -> None:
    code = (
        "import sys\n"
        "from simulator import generate_room, SimSettings\n"
        "generate_room(0, 1).geometry(SimSettings().radius2_cells)\n"
        "print(sorted(m for m in sys.modules if m.startswith('scipy.ndimage')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
