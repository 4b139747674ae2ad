"""PRISM's own verification tests (``tests/data/prism-tests/``): every property
with a RESULT line, checked by ``ltlmdp check --props`` (:mod:`benchmarks.prism_suite`).

No answer may be wrong; every property in scope -- P operators (``Pmax=?``, ``Pmin=?``,
``P=?``, ``P~p``, in filters and expressions) over LTL or step-bounded path formulas,
rewards (``R``: ``F``, ``C``, ``C<=k``, ``I=k``, long-run ``S``) and steady state
(``S``), the path quantifiers ``E``/``A`` and nested operators -- must pass; the only ones
not supported are those PRISM does not support either (their RESULT says so). (The long-run ``S`` forms are computed by :mod:`checker.longrun`, of the
branch ``longrun``; the reward files of ``dtmcs/rewards`` and ``mdps/rewards`` with
action rewards need the builder of the branch ``builder``: both are needed for this test
to pass.) The table per folder is printed (``-s``).
"""

from __future__ import annotations

import re

import pytest

from benchmarks.prism_suite import SUITE, run_suite, table

#: PRISM's own answer for what it does not support (``E [ F[1,2] ... ]``)
OUT_OF_SCOPE = re.compile(r"not supported", re.I)


@pytest.fixture(scope="module")
def outcomes(bench_data):
    assert SUITE.is_dir(), SUITE
    return run_suite()


def test_no_wrong_answer_and_every_in_scope_property_passes(outcomes):
    print("\n" + table(outcomes))
    wrong = [o for o in outcomes if o.verdict == "wrong"]
    assert not wrong, "\n".join(f"{o.folder}/{o.file}:{o.line} {o.text}: expected {o.expected}, "
                                f"got {o.got}" for o in wrong)
    unsupported = [o for o in outcomes if o.verdict == "not supported"]
    in_scope_unsupported = [o for o in unsupported if not OUT_OF_SCOPE.search(o.expected)]
    assert not in_scope_unsupported, [(o.file, o.line, o.text, o.got) for o in in_scope_unsupported]
    passed = [o for o in outcomes if o.verdict == "passed"]
    assert len(passed) >= 300 and len(passed) + len(unsupported) == len(outcomes)


def test_the_runner_reads_result_lines():
    from benchmarks.prism_suite import expected_results

    text = ("// RESULT: 1/6\nP=? [ F x=1 ]\n\n// RESULT (c=false): Error \"accuracy\"\n"
            "// RESULT (c=true): true\nP>=0.1 [ F x=1 ]\nP=? [ G x=1 ]\n// RESULT: 5/6 = 0.833\n"
            "P=? [ X x=1 ]\n")
    exps = expected_results(text, [2, 6, 7, 9])
    assert [(e.kind, e.value) for e in exps[0]] == [("number", 1 / 6)]
    assert [(e.kind, e.when) for e in exps[1]] == [("error", {"c": "false"}), ("bool", {"c": "true"})]
    assert exps[2] == [] and exps[3][0].value == pytest.approx(5 / 6)
