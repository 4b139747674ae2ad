"""The process settings the ``ltlmdp`` command makes before numpy loads."""

import os
import subprocess
import sys

import pytest

_PROBE = ("import ltlmdp.cli, numpy; "
          "print(os.environ['OPENBLAS_NUM_THREADS'], numpy._core.multiarray._get_madvise_hugepage())")


def _probe(**env):
    full = {k: v for k, v in os.environ.items()
            if k not in ("OPENBLAS_NUM_THREADS", "NUMPY_MADVISE_HUGEPAGE")}
    full.update(env)
    out = subprocess.run([sys.executable, "-c", "import os; " + _PROBE], env=full,
                         capture_output=True, text=True, check=True)
    return out.stdout.split()


def test_the_command_runs_one_blas_thread_and_asks_for_no_huge_pages():
    """Unless the environment says otherwise: one BLAS thread, no huge-page requests
    from numpy (compaction stalls on first touch; see ltlmdp.cli's docstring)."""
    assert _probe() == ["1", "False"]


@pytest.mark.parametrize("value, want", [("1", "True"), ("0", "False")])
def test_the_users_own_settings_are_kept(value, want):
    assert _probe(NUMPY_MADVISE_HUGEPAGE=value, OPENBLAS_NUM_THREADS="2") == ["2", want]
