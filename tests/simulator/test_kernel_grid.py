"""The room as the kernel reads it: where the centre may be, and where no bump probe can fire."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from simulator.footprint import kernel_grid, probe_reach, quiet_cells
from simulator.roomgen import generate_room
from simulator.settings import SimSettings
from tests.factories import box_room

S = SimSettings()
PROBE = S.bump_distance_radii * S.radius_cells


def _landed(probe_dist: float, n: int = 400_000) -> set[tuple[int, int]]:
    """(dy, dx) of the cells probes land in, from centres in cell (100, 100), the kernel's sums."""
    rng = np.random.default_rng(5)
    x, y = 100 + rng.random(n), 100 + rng.random(n)
    th, a = rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n)
    ch, sh, pc, ps = np.cos(th), np.sin(th), np.cos(a), np.sin(a)
    px = (x + probe_dist * (ch * pc - sh * ps)).astype(np.int64)
    py = (y + probe_dist * (sh * pc + ch * ps)).astype(np.int64)
    return set(zip((py - 100).tolist(), (px - 100).tolist(), strict=True))


@pytest.mark.parametrize("probe_dist", [0.0, 1.0, 2.5, PROBE, 6.3])
def test_probe_reach_holds_every_cell_a_probe_lands_in(probe_dist: float) -> None:
    reach, landed = set(probe_reach(probe_dist)), _landed(probe_dist)
    assert landed <= reach
    rim = {
        (dy, dx)
        for dy, dx in reach
        if {(dy + 1, dx), (dy - 1, dx), (dy, dx + 1), (dy, dx - 1)} - reach
    }
    if probe_dist % 1:  # and its rim is tight (away from whole distances, where the margin adds)
        assert rim <= landed


def test_probe_reach_of_the_default_robot() -> None:
    reach = set(probe_reach(PROBE))
    assert max(dx for _, dx in reach) == 4
    assert {(4, 2), (3, 3), (2, 4)} <= reach
    assert not {(4, 3), (4, 4), (3, 4)} & reach
    assert len(reach) == 81 - 12


def _quiet_by_shifts(region: npt.NDArray[np.bool_], probe_dist: float) -> npt.NDArray[np.bool_]:
    rows, cols = region.shape
    k = 8
    padded = np.zeros((rows + 2 * k, cols + 2 * k), bool)
    padded[k:-k, k:-k] = region
    out = np.ones_like(region)
    for dy, dx in probe_reach(probe_dist):
        out &= padded[k + dy : k + dy + rows, k + dx : k + dx + cols]
    return out


@pytest.mark.parametrize("probe_dist", [0.0, PROBE, 6.3])
def test_quiet_cells_are_those_whose_probes_all_stay_in_the_region(probe_dist: float) -> None:
    for room in (box_room(pillars=True), generate_room(11, 2)):
        region = room.geometry(S.radius2_cells).region
        quiet = quiet_cells(region, probe_dist)
        assert np.array_equal(quiet, _quiet_by_shifts(region, probe_dist))
        assert 0 < quiet.sum() < region.sum()


def test_kernel_grid_holds_both_bits_and_is_kept() -> None:
    room = generate_room(11, 3)
    g = room.geometry(S.radius2_cells)
    grid = kernel_grid(g, PROBE)
    assert grid.dtype == np.uint8
    assert np.array_equal(grid & 1, g.fits_flat)
    assert np.array_equal((grid >> 1) & 1, quiet_cells(g.region, PROBE).ravel())
    assert not (grid >> 2).any()
    assert kernel_grid(g, PROBE) is grid
    assert not np.array_equal(kernel_grid(g, 2 * PROBE), grid)
