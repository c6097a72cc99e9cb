"""Hypothesis profiles for the whole suite, loaded before any test module is imported (a
``@settings`` made at import inherits what it does not set from the profile loaded then).

- ``deterministic`` (the default; the README's ``python -m pytest`` and CI): the same examples
  every run (``derandomize``: drawn from a hash of each test), no example database (a failure
  found once on one machine is not replayed there forever after), no deadline and no
  too-slow health check (both measure time, which load on a shared machine changes).
- ``explore``: fresh random examples every run, the falsifying example printed with the blob
  that replays it; ``HYPOTHESIS_PROFILE=explore python -m pytest``. Keep what it finds as an
  ``@example`` on the test, then fix the code.

Each test keeps its own ``max_examples``; the profiles' value is for tests that set none.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

_COMMON = dict(max_examples=50, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("deterministic", derandomize=True, **_COMMON)
settings.register_profile("explore", derandomize=False, print_blob=True, **_COMMON)

PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "deterministic")
if PROFILE not in ("deterministic", "explore"):
    raise pytest.UsageError(f"HYPOTHESIS_PROFILE={PROFILE!r}: choose deterministic (the default) or explore")
settings.load_profile(PROFILE)


@pytest.fixture
def processes():
    """Start processes through this (``processes.start(argv, ...)``): each in its own process
    group, killed with its children when the test ends, passed or failed (tests/prockit.py)."""
    from prockit import Processes

    started = Processes()
    try:
        yield started
    finally:
        started.stop_all()
