"""System tools the suite needs beside Python (Chromium, wrk, PostgreSQL's binaries).

A test that needs one that is absent is skipped with a one-line reason naming the Debian package
to install; with ``FLEETREC_REQUIRE_SYSTEM_TOOLS=1`` (set by ``.ci/run``) it fails instead, so CI
never passes by skipping.
"""

from __future__ import annotations

import os

import pytest

REQUIRE_SYSTEM_TOOLS = os.environ.get("FLEETREC_REQUIRE_SYSTEM_TOOLS", "") not in ("", "0")


def require(present: bool, what: str, package: str) -> None:
    """Skip (or fail, when tools are required) unless ``present``; name the package to install."""
    if present:
        return
    reason = f"{what} not found: apt-get install {package}"
    if REQUIRE_SYSTEM_TOOLS:
        pytest.fail(f"{reason} (FLEETREC_REQUIRE_SYSTEM_TOOLS is set)", pytrace=False)
    pytest.skip(reason)
