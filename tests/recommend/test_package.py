"""The recommend package's face: its names resolve, and configuring loads no kernel."""

from __future__ import annotations

import subprocess
import sys

import pytest

import recommend


def test_every_declared_name_resolves_and_no_other() -> None:
    names = recommend.__all__
    assert {"RecommenderConfig", "RoomHistory", "KnnPredictor", "Strategy", "STRATEGIES"} <= set(
        names
    )
    for name in names:
        getattr(recommend, name)
    with pytest.raises(
        AttributeError, match=r"^module 'recommend' has no attribute 'knn_predict'$"
    ):
        recommend.knn_predict  # noqa: B018


def test_configuring_loads_neither_numba_nor_scipy() -> None:
    code = (
        "import sys; from recommend import RecommenderConfig; RecommenderConfig(); "
        "print(' '.join(m for m in ('numba', 'scipy') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
