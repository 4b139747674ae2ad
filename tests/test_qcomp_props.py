"""QComp MDPs (``tests/data/qcomp/``) and DTMCs (``tests/data/qcomp-dtmc/``) through
``ltlmdp check --props FILE --property NAME --const ...``: every probabilistic-reachability
result must equal the exact reference value of ``index.json`` (relative error at most 1e-9;
a Boolean exactly), and every expected-reward and expected-steps result of both sets up to
10^6 states within 1e-6 relative (an infinite one infinite, ``"Infinity"`` in the JSON,
bounds included); the reference must lie within the reported bounds. The instances of at
most 20,000 states (``index.json``'s count) run in the normal suite, the others under
``-m slow``."""

from __future__ import annotations

import json
import math

import pytest

from benchmarks.bench_props import (DTMC_FAMILIES, QCOMP_DTMC, QUICK_STATES, qcomp_instances,
                                    reward_instances)
from clirun import run_cli

ALL = qcomp_instances()
SMALL = [i for i in ALL if i.states <= QUICK_STATES]
LARGE = [i for i in ALL if i.states > QUICK_STATES]
DTMC = qcomp_instances(DTMC_FAMILIES, root=QCOMP_DTMC)
REWARDS = reward_instances()
SMALL_REWARDS = [i for i in REWARDS if i.states <= QUICK_STATES]
LARGE_REWARDS = [i for i in REWARDS if i.states > QUICK_STATES]
#: expected rewards: relative error against the exact reference
REWARD_RELATIVE = 1e-6


#: haddad-monmege is built to defeat floating-point iteration (a return to x=N is almost
#: sure, an escape to 0 has probability 2^-(N-1) per excursion): the checker's bounds
#: certify it, or its exact solve (checker.exact) answers
DTMC_SMALL = [i for i in DTMC if i.states <= QUICK_STATES]
DTMC_LARGE = [i for i in DTMC if i.states > QUICK_STATES]


def check_instance(inst):
    argv = ["check", str(inst.model), "--props", str(inst.props), "--property", inst.prop, "--json"]
    if inst.constants:
        argv += ["--const", inst.constants]
    rc, out, err = run_cli(argv)
    assert rc in (0, 1), (inst.name, err)
    (p,) = json.loads(out)["properties"]
    ref = inst.reference
    if isinstance(ref, bool):
        assert p["value"] is ref and rc == (0 if ref else 1), (inst.name, p)
        return
    exact = float(ref)
    v = p["value"]
    assert math.isclose(v, exact, rel_tol=1e-9, abs_tol=0.0) or v == exact, (inst.name, v, exact)
    lo, hi = p["bounds"]
    assert lo <= exact * (1 + 1e-12) and exact * (1 - 1e-12) <= hi, (inst.name, p["bounds"], exact)


def check_reward(inst):
    argv = ["check", str(inst.model), "--props", str(inst.props), "--property", inst.prop, "--json"]
    if inst.constants:
        argv += ["--const", inst.constants]
    rc, out, err = run_cli(argv)
    assert rc == 0, (inst.name, err)
    (p,) = json.loads(out)["properties"]
    ref = inst.reference
    if ref == math.inf:
        assert p["value"] == "Infinity" and p["bounds"] == ["Infinity", "Infinity"], (inst.name, p)
        return
    exact = float(ref)
    v = p["value"]
    assert isinstance(v, float) and abs(v - exact) <= REWARD_RELATIVE * abs(exact), (inst.name, v, exact)
    lo, hi = (math.inf if b == "Infinity" else b for b in p["bounds"])
    # a reference computed by value iteration (index.json's note without "exact") is
    # itself known only to about the tolerance, and our bounds may be tighter than that
    slack = 1e-12 if inst.exact else REWARD_RELATIVE
    assert lo <= exact * (1 + slack) and exact * (1 - slack) <= hi, (inst.name, p["bounds"], exact)


def test_the_reward_instance_list_covers_the_kinds(bench_data):
    kinds = {(i.family, i.kind) for i in REWARDS}
    assert {k for _, k in kinds} == {"exp-reward", "exp-steps", "exp-reward-step-bounded"}
    assert {f for f, _ in kinds} == {"consensus", "csma", "eajs", "firewire", "wlan",
                                     "resource-gathering", "egl", "herman", "leader_sync",
                                     "oscillators", "haddad-monmege"}
    assert any(i.reference == math.inf for i in SMALL_REWARDS)
    assert len(REWARDS) >= 120 and max(i.states for i in REWARDS) > 900_000


@pytest.mark.parametrize("inst", SMALL_REWARDS, ids=lambda i: i.name)
def test_small_reward_instances_match_the_reference(inst, bench_data):
    check_reward(inst)


@pytest.mark.slow
@pytest.mark.parametrize("inst", LARGE_REWARDS, ids=lambda i: i.name)
def test_large_reward_instances_match_the_reference(inst, bench_data):
    check_reward(inst)


def test_the_instance_list_covers_the_families(bench_data):
    fams = {i.family for i in ALL}
    assert fams == {"consensus", "csma", "firewire_dl", "wlan", "wlan_dl", "zeroconf", "zeroconf_dl",
                    "ij", "rabin", "pnueli-zuck", "philosophers-mdp"}
    assert len(SMALL) >= 40 and max(i.states for i in ALL) >= 500_000


@pytest.mark.parametrize("inst", SMALL, ids=lambda i: i.name)
def test_small_instances_match_the_reference(inst, bench_data):
    check_instance(inst)


@pytest.mark.slow
@pytest.mark.parametrize("inst", LARGE, ids=lambda i: i.name)
def test_large_instances_match_the_reference(inst, bench_data):
    check_instance(inst)


def test_the_dtmc_list_covers_the_families(bench_data):
    assert {i.family for i in DTMC} == set(DTMC_FAMILIES)
    assert {i.prop for i in DTMC if i.family == "haddad-monmege"} == {"target"}
    assert len(DTMC_SMALL) >= 40 and max(i.states for i in DTMC) >= 300_000


@pytest.mark.parametrize("inst", DTMC_SMALL, ids=lambda i: i.name)
def test_small_dtmcs_match_the_reference(inst, bench_data):
    check_instance(inst)


@pytest.mark.slow
@pytest.mark.parametrize("inst", DTMC_LARGE, ids=lambda i: i.name)
def test_large_dtmcs_match_the_reference(inst, bench_data):
    check_instance(inst)
