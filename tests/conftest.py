"""Shared test configuration.

``BENCHMARKS`` is the benchmark data the suite reads: the copies of public benchmark
sets kept in the repository (``tests/data``, see its README for each set's source and
licence), or the folder named by ``LTLMDP_DATA``. The suite needs nothing outside the
checkout.
"""

from __future__ import annotations

import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
TESTS = ROOT / "tests"
# the benchmarks package and the suite's helper modules (clirun, prism_gen, the test
# modules others import from), however pytest was started: from elsewhere, or with
# --import-mode=importlib, which puts neither folder on the path
for _folder in (TESTS, ROOT):
    if str(_folder) not in sys.path:
        sys.path.insert(0, str(_folder))

from benchmarks.instances import DATA as BENCHMARKS  # noqa: E402


@pytest.fixture(scope="session")
def bench_data() -> pathlib.Path:
    """The benchmark data folder (``tests/data`` or ``$LTLMDP_DATA``)."""
    return BENCHMARKS
