"""The splits a room belongs to: the build's training and test rooms, and the fleet's."""

from __future__ import annotations

from typing import Literal, get_args

Split = Literal["train", "test", "fleet"]
SPLITS: tuple[Split, ...] = get_args(Split)
