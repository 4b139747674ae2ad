"""JANI models (:mod:`ltlmdp.jani`) against Storm and against the PRISM front end.

- every instance of ``tests/data/qcomp-jani`` (at most 10^6 states by ``index.json``)
  builds to Storm's full model (``stormpy.parse_jani_model`` + ``build_model``, no
  property): states, choices, transitions, initial states, and the states of every
  label Storm makes (the transient Boolean variables, ``init``, ``deadlock``); the
  instances of at most 20,000 states run in the normal suite, the others under
  ``-m slow``;
- consensus and zeroconf from the JANI file and from the PRISM file of
  ``tests/data/qcomp`` build to the same model: the same states (by valuation) and,
  state by state, the same choices (as sets of (successor valuation, probability));
- the reader's semantics on small hand-written models: assignment indices, local
  variables, synchronisation vectors with ``null``, edges no vector names, a byte-order
  mark, ``restrict-initial``, variables without an initial value.
"""

from __future__ import annotations

import json
import math
from collections import Counter

import numpy as np
import pytest

from benchmarks.bench_props import QUICK_STATES, jani_instances
from ltlmdp.errors import JaniError
from ltlmdp.jani import parse_program, read_jani
from ltlmdp.jani import build as build_jani
from ltlmdp.prism import read_prism

ALL = jani_instances()
_seen: set = set()
BUILDS = []
for _i in ALL:
    if (_i.model, _i.constants) not in _seen:
        _seen.add((_i.model, _i.constants))
        BUILDS.append(_i)
SMALL = [pytest.param(i, id=i.name) for i in BUILDS if i.states <= QUICK_STATES]
LARGE = [pytest.param(i, id=i.name, marks=pytest.mark.slow) for i in BUILDS if i.states > QUICK_STATES]


def _consts(text: str) -> dict[str, str]:
    return dict(item.split("=", 1) for item in filter(None, text.split(",")))


def test_the_instances_cover_the_families():
    assert {i.family for i in BUILDS} == {
        "beb", "blocksworld", "echoring", "elevators", "exploding-blocksworld",
        "rectangle-tireworld", "tireworld", "triangle-tireworld", "coupon", "consensus", "zeroconf"}


@pytest.mark.storm
@pytest.mark.parametrize("inst", SMALL + LARGE)
def test_builds_as_storm(inst):
    pytest.importorskip("stormpy")
    from jani_storm import storm_jani

    ours = read_jani(inst.model, _consts(inst.constants))
    storm, _, _ = storm_jani(inst.model, inst.constants)
    assert (ours.n_states, ours.n_choices, ours.n_transitions, len(ours.initial_states)) == (
        storm.nr_states, storm.nr_choices, storm.nr_transitions, len(storm.initial_states))
    for lab in storm.labeling.get_labels():
        assert int(ours.labels[lab].sum()) == storm.labeling.get_states(lab).get_number_of_set_bits(), lab


def _choices_by_valuation(m):
    """valuation -> multiset of choices, each a frozenset of (successor valuation, probability)."""
    val = m.valuations
    names = list(val.names)
    rows = [tuple(int(x) for x in r) for r in np.asarray(val.values)]
    order = np.argsort(names)
    keyed = [tuple(r[k] for k in order) for r in rows]
    out = {}
    for s in range(m.n_states):
        choices = []
        for c in m.choices_of(s):
            succ, prob = m.successors(c)
            choices.append(frozenset((keyed[t], round(float(p), 12)) for t, p in zip(succ, prob)))
        out[keyed[s]] = Counter(choices)
    return sorted(names), out


PAIRS = [("consensus", "consensus.2", "K=2"), ("consensus", "consensus.2", "K=4"),
         ("consensus", "consensus.4", "K=2"), ("zeroconf", "zeroconf", "N=20,K=2,reset=true"),
         ("zeroconf", "zeroconf", "N=1000,K=4,reset=true")]


@pytest.mark.parametrize("fam,stem,consts", [
    pytest.param(*p, id=f"{p[1]} {p[2]}", marks=[pytest.mark.slow] if p[1] == "consensus.4" else [])
    for p in PAIRS])
def test_prism_and_jani_give_the_same_model(bench_data, fam, stem, consts):
    c = _consts(consts)
    a = read_prism(bench_data / "qcomp" / fam / f"{stem}.prism", c)
    b = read_jani(bench_data / "qcomp-jani" / fam / f"{stem}.jani", c)
    assert (a.n_states, a.n_choices, a.n_transitions) == (b.n_states, b.n_choices, b.n_transitions)
    na, ca = _choices_by_valuation(a)
    nb, cb = _choices_by_valuation(b)
    assert na == nb
    assert ca == cb
    ia = {tuple(r) for r in np.asarray(a.valuations.values)[a.initial_states]}
    ib = {tuple(r) for r in np.asarray(b.valuations.values)[b.initial_states]}
    assert ia == ib


# ------------------------------------------------------------ hand-made models
def _model(automata, variables=(), syncs=None, actions=(), **extra):
    doc = {"jani-version": 1, "name": "t", "type": "mdp", "actions": [{"name": a} for a in actions],
           "variables": list(variables), "automata": automata,
           "system": {"elements": [{"automaton": a["name"]} for a in automata]}, **extra}
    if syncs is not None:
        doc["system"]["syncs"] = syncs
    return doc


def _int(name, lo, hi, init=0, **kw):
    return {"name": name, "type": {"kind": "bounded", "base": "int", "lower-bound": lo,
                                   "upper-bound": hi}, "initial-value": init, **kw}


def _edge(guard, dests, action=None, location="l"):
    e = {"location": location, "guard": {"exp": guard}, "destinations": dests}
    if action is not None:
        e["action"] = action
    return e


def _build(doc, **kw):
    return build_jani(parse_program(doc, source="t.jani"), **kw)[0]


def _valuations(m):
    return sorted(tuple(int(x) for x in r) for r in np.asarray(m.valuations.values))


def test_assignment_indices_apply_in_order():
    # index 0: y := x; index 1: x := y + 1 (sees the new y), z := y (also)
    auto = {"name": "A", "locations": [{"name": "l"}], "initial-locations": ["l"], "edges": [
        _edge({"op": "=", "left": "x", "right": 1}, [{"location": "l", "assignments": [
            {"ref": "x", "value": {"op": "+", "left": "y", "right": 1}, "index": 1},
            {"ref": "y", "value": "x"},
            {"ref": "z", "value": "y", "index": 1}]}])]}
    m = _build(_model([auto], [_int("x", 0, 5, 1), _int("y", 0, 5, 0), _int("z", 0, 5, 0)]))
    assert _valuations(m) == [(1, 0, 0), (2, 1, 1)]


def test_synchronisation_vectors():
    # A and B synchronise on a (result go), A alone on b; B's edge with action c is in no
    # vector: never taken; silent edges interleave
    a = {"name": "A", "locations": [{"name": "l"}], "initial-locations": ["l"], "edges": [
        _edge({"op": "<", "left": "x", "right": 2}, [{"location": "l", "assignments": [
            {"ref": "x", "value": {"op": "+", "left": "x", "right": 1}}]}], "a"),
        _edge({"op": "=", "left": "x", "right": 2}, [{"location": "l", "assignments": [
            {"ref": "x", "value": 0}]}], "b")]}
    b = {"name": "B", "locations": [{"name": "l"}, {"name": "m"}], "initial-locations": ["l"],
         "variables": [_int("y", 0, 3, 0)], "edges": [
        _edge(True, [{"location": "m"}], "a"),
        _edge(True, [{"location": "l"}], "a", location="m"),
        _edge(True, [{"location": "l", "assignments": [{"ref": "y", "value": 3}]}], "c"),
        _edge({"op": "<", "left": "y", "right": 1}, [{"location": "m", "assignments": [
            {"ref": "y", "value": 1}]}], location="m")]}
    c = {"name": "C", "locations": [{"name": "l"}], "initial-locations": ["l"],
         "variables": [_int("y", 0, 1, 0)], "edges": []}
    doc = _model([a, b, c], [_int("x", 0, 3, 0)], actions=["a", "b", "c", "go"],
                 syncs=[{"synchronise": ["a", "a", None], "result": "go"},
                        {"synchronise": ["b", None, None]}])
    m = _build(doc)
    names = list(m.valuations.names)
    assert names == ["x", "B.y", "C.y", "B.location"]     # y twice: named by automaton
    got = [(v[0], v[1], v[3]) for v in _valuations(m)]
    # B.y becomes 1 only by B's silent edge at m; 3 never (action c is in no vector)
    assert got == [(0, 0, 0), (0, 1, 0), (1, 0, 1), (1, 1, 1), (2, 0, 0), (2, 1, 0)]
    assert set(m.action_names) >= {"go", "syncs[1]", "B:3"}


def test_byte_order_mark_and_restrict_initial(tmp_path):
    auto = {"name": "A", "locations": [{"name": "l"}], "initial-locations": ["l"], "edges": [
        _edge(True, [{"location": "l"}])]}
    doc = _model([auto], [{"name": "x", "type": {"kind": "bounded", "base": "int",
                                                  "lower-bound": 0, "upper-bound": 4}},
                          {"name": "b", "type": "bool"}],
                 **{"restrict-initial": {"exp": {"op": "∧", "left": {"op": "≥", "left": "x", "right": 3},
                                                  "right": "b"}}})
    p = tmp_path / "m.jani"
    p.write_bytes(b"\xef\xbb\xbf" + json.dumps(doc).encode())
    m = read_jani(p)
    assert len(m.initial_states) == 2 and _valuations(m) == [(3, 1), (4, 1)]


def test_unsupported_features_are_refused_by_name():
    auto = {"name": "A", "locations": [{"name": "l"}], "initial-locations": ["l"], "edges": []}
    for feat in ("arrays", "functions", "datatypes", "nondet-selection"):
        with pytest.raises(JaniError, match=f"features\\[0\\]: the feature '{feat}' is not supported"):
            parse_program(_model([auto], [_int("x", 0, 1)], features=[feat]), source="t.jani")


def test_a_transient_real_is_a_reward_structure():
    auto = {"name": "A", "locations": [{"name": "l", "transient-values": [
        {"ref": "r", "value": {"op": "*", "left": 2, "right": "x"}}]}], "initial-locations": ["l"],
        "edges": [_edge({"op": "<", "left": "x", "right": 2}, [
            {"location": "l", "probability": {"exp": 0.5},
             "assignments": [{"ref": "x", "value": {"op": "+", "left": "x", "right": 1}},
                             {"ref": "q", "value": 4}]},
            {"location": "l", "probability": {"exp": 0.5}}])]}
    m = _build(_model([auto], [_int("x", 0, 2), {"name": "r", "type": "real", "transient": True,
                                                   "initial-value": 0},
                               {"name": "q", "type": "real", "transient": True, "initial-value": 0}]))
    x = np.asarray(m.valuations.values)[:, 0]
    assert np.array_equal(m.state_rewards["r"], 2.0 * x)
    # q: 4 on the destination taken with probability 1/2: an expected 2 per step
    act = m.action_rewards["q"]
    assert set(np.round(act, 12).tolist()) == {2.0, 0.0}


# ------------------------------------------------------------------ properties
def _prop_cases():
    out = []
    for inst in ALL:
        index = json.loads((inst.model.parent / "index.json").read_text())
        kinds = {p["name"]: p["type"] for p in index["properties"]}
        for prop, ref in inst.results:
            marks = [pytest.mark.slow] if inst.states > QUICK_STATES else []
            out.append(pytest.param(inst, prop, ref, kinds[prop], id=f"{inst.name}: {prop}",
                                    marks=marks))
    return out


#: the property kinds of index.json that ltlmdp checks; the others must be named as not
#: supported, per property
SUPPORTED_KINDS = {"prob-reach", "exp-reward", "prob-reach-reward-bounded"}


@pytest.mark.parametrize("inst,prop,ref,kind", _prop_cases())
def test_properties_match_the_reference(inst, prop, ref, kind):
    from clirun import run_cli

    argv = ["check", str(inst.model), "--props", str(inst.model), "--property", prop, "--json"]
    if inst.constants:
        argv += ["--const", inst.constants]
    rc, out, err = run_cli(argv)
    (p,) = json.loads(out)["properties"]
    if kind not in SUPPORTED_KINDS:
        assert rc == 2 and p.get("not_supported") is True, (p, err)
        assert p["error"].startswith("not supported: "), p
        return
    assert rc in (0, 1), err
    if isinstance(ref, bool):
        assert p["value"] is ref
        return
    exact = float(ref)
    assert math.isclose(p["value"], exact, rel_tol=1e-6) or p["value"] == exact, (p, exact)
    lo, hi = p["bounds"]
    assert lo <= exact * (1 + 1e-12) and exact * (1 - 1e-12) <= hi, (p["bounds"], exact)


# ------------------------------------------------------------------ convert
CONVERT = [("models", "coin2-2.nm", ""), ("models", "mutual4.nm", ""), ("models", "phil-nofair4.nm", ""),
           ("models", "robot.nm", ""), ("models", "two_dice.nm", ""), ("models", "rooms.prism", ""),
           ("qcomp/consensus", "consensus.2.prism", "K=2"),
           ("qcomp/zeroconf", "zeroconf.prism", "N=20,K=2,reset=true"),
           ("qcomp-dtmc/brp", "brp.prism", "N=16,MAX=2")]


@pytest.mark.parametrize("folder,name,consts", CONVERT, ids=[c[1] for c in CONVERT])
def test_convert_prism_to_jani(tmp_path, bench_data, folder, name, consts):
    """The JANI file convert writes: Storm reads it back with our PRISM build's sizes and
    labels, and our JANI reader builds it to the same model (same numbering, rewards)."""
    from clirun import run_cli

    src = bench_data / folder / name
    if not src.exists():
        pytest.fail(f"missing test data {src}")
    out = tmp_path / "m.jani"
    argv = ["convert", str(src), str(out)] + (["--const", consts] if consts else [])
    rc, _, err = run_cli(argv)
    assert rc == 0, err
    ours = read_prism(src, _consts(consts))
    back = read_jani(out)
    assert (ours.n_states, ours.n_choices, ours.n_transitions) == (back.n_states, back.n_choices,
                                                                   back.n_transitions)
    for arr in ("row_starts", "indptr", "succ", "prob", "initial_states"):
        assert np.array_equal(getattr(ours, arr), getattr(back, arr)), arr
    for lab in ours.labels:
        assert np.array_equal(ours.labels[lab], back.labels[lab]), lab
    assert back.kind == ours.kind
    for r in ours.state_rewards:
        assert np.array_equal(ours.state_rewards[r], back.state_rewards[r]), r
    for r in ours.action_rewards:
        assert np.allclose(ours.action_rewards[r], back.action_rewards[r]), r
    pytest.importorskip("stormpy")
    from jani_storm import storm_jani

    storm, _, _ = storm_jani(out)
    assert (storm.nr_states, storm.nr_choices, storm.nr_transitions) == (
        ours.n_states, ours.n_choices, ours.n_transitions)
    for lab in ours.labels:
        if lab in storm.labeling.get_labels():
            assert storm.labeling.get_states(lab).get_number_of_set_bits() == int(ours.labels[lab].sum())


def test_convert_jani_to_drn(tmp_path, bench_data):
    from clirun import run_cli

    from ltlmdp.io import read_drn

    src = bench_data / "qcomp-jani" / "consensus" / "consensus.2.jani"
    rc, out, err = run_cli(["convert", str(src), str(tmp_path / "m.drn"), "--const", "K=2"])
    assert rc == 0, err
    a = read_jani(src, {"K": "2"})
    b = read_drn(tmp_path / "m.drn")
    assert (b.n_states, b.n_choices, b.n_transitions) == (a.n_states, a.n_choices, a.n_transitions)
    want = {k: int(v.sum()) for k, v in a.labels.items() if v.any()}   # (DRN has no empty label)
    assert {k: int(v.sum()) for k, v in b.labels.items() if k in want} == want


def test_an_edge_in_two_vectors_and_a_shared_result():
    # A's edge a takes part in two vectors (with B's b and with B's c), both named r:
    # one edge, two choices named r; B's edges b and c lead to different values
    a = {"name": "A", "locations": [{"name": "l"}], "initial-locations": ["l"], "edges": [
        _edge({"op": "=", "left": "x", "right": 0}, [
            {"location": "l", "probability": {"exp": 0.5}, "assignments": [{"ref": "x", "value": 1}]},
            {"location": "l", "probability": {"exp": 0.5}, "assignments": [{"ref": "x", "value": 2}]}],
            "a")]}
    b = {"name": "B", "locations": [{"name": "l"}], "initial-locations": ["l"], "edges": [
        _edge(True, [{"location": "l", "assignments": [{"ref": "y", "value": 1}]}], "b"),
        _edge(True, [{"location": "l", "assignments": [{"ref": "y", "value": 2}]}], "c")]}
    doc = _model([a, b], [_int("x", 0, 2), _int("y", 0, 2)], actions=["a", "b", "c", "r"],
                 syncs=[{"synchronise": ["a", "b"], "result": "r"},
                        {"synchronise": ["a", "c"], "result": "r"}])
    m = _build(doc)
    assert _valuations(m) == [(0, 0), (1, 1), (1, 2), (2, 1), (2, 2)]
    init_choices = [m.choice_names()[c] for c in m.choices_of(m.initial)]
    assert init_choices == ["r", "r"]
    for c in m.choices_of(m.initial):
        succ, prob = m.successors(c)
        assert sorted(prob.tolist()) == [0.5, 0.5]


def _index_counts(inst) -> list[int]:
    index = json.loads((inst.model.parent / "index.json").read_text())
    for f in index["files"]:
        if f["file"] != inst.model.name:
            continue
        for ov in f["open-parameter-values"]:
            vals = ",".join(f"{v['name']}=" + (("true" if v["value"] else "false")
                                              if isinstance(v["value"], bool) else str(v["value"]))
                            for v in ov.get("values", []))
            if vals == inst.constants:
                return [s["number"] for s in ov["states"]]
    raise AssertionError(f"{inst.name} not in index.json")


#: zeroconf's index.json counts Storm's full build (670 states for K=2); with the
#: properties' cut at the target states ours has fewer (659), as our build of the PRISM
#: file with its property file has
CUT_BELOW_INDEX = {"zeroconf"}


@pytest.mark.parametrize("inst", [pytest.param(i, id=i.name) for i in BUILDS if i.states <= QUICK_STATES])
def test_the_property_cut_build_has_index_jsons_state_count(inst):
    """Built for all its properties (states that decide them not expanded, as Storm does),
    an instance has the state count index.json gives (Storm's)."""
    from clirun import run_cli

    argv = ["check", str(inst.model), "--props", str(inst.model), "--json"]
    if inst.constants:
        argv += ["--const", inst.constants]
    rc, out, err = run_cli(argv)
    states = json.loads(out)["model"]["states"]
    counts = _index_counts(inst)
    if inst.family in CUT_BELOW_INDEX:
        assert states < min(counts)
    else:
        assert states in counts, (states, counts)


# ------------------------------------------------------------ random programs
@pytest.mark.parametrize("seed", [pytest.param(s, marks=[pytest.mark.slow] if s >= 12 else [])
                                  for s in range(212)])
def test_random_programs_through_jani(tmp_path, seed):
    """A random PRISM program (tests/prism_gen.py: renamed modules, synchronisation, init
    blocks, DTMCs), written as JANI and read back, builds to the PRISM build's model; Storm
    builds the JANI file to the same sizes."""
    from prism_gen import random_program

    from ltlmdp.jani.writer import write_jani
    from ltlmdp.prism import build, check, parse_model

    gen = random_program(seed)
    program = check(parse_model(gen.text, source="p.nm"), gen.constants)
    ours = build(program)[0]
    path = tmp_path / "p.jani"
    write_jani(program, path)
    back = read_jani(path)
    for arr in ("row_starts", "indptr", "succ", "prob", "initial_states"):
        assert np.array_equal(getattr(ours, arr), getattr(back, arr)), (arr, gen.text)
    for lab in ours.labels:
        assert np.array_equal(ours.labels[lab], back.labels[lab]), (lab, gen.text)
    pytest.importorskip("stormpy")
    from jani_storm import storm_jani

    storm, _, _ = storm_jani(path)
    assert (storm.nr_states, storm.nr_choices, storm.nr_transitions, len(storm.initial_states)) == (
        ours.n_states, ours.n_choices, ours.n_transitions, len(ours.initial_states)), gen.text


def random_jani(seed: int) -> dict:
    """A random JANI MDP or DTMC: 2-3 automata of 1-3 locations, each with a local variable,
    a global int and bool, silent and labelled edges, synchronisation vectors (some with
    ``null``, some actions in no vector), assignment indices, probabilistic destinations,
    a transient Boolean label and restrict-initial."""
    rng = np.random.default_rng(seed)
    n_aut = int(rng.integers(2, 4))
    acts = ["a", "b", "c"]
    automata = []
    for k in range(n_aut):
        n_loc = int(rng.integers(1, 4))
        hi = int(rng.integers(1, 4))
        x = "x"

        def cmp():
            v, top = (x, hi) if rng.random() < 0.6 else ("g", 3)
            return {"op": str(rng.choice(["=", "≠", "<", "≤", ">", "≥"])), "left": v,
                    "right": int(rng.integers(0, top + 1))}

        edges = []
        for _ in range(int(rng.integers(2, 6))):
            act = None if rng.random() < 0.4 else str(rng.choice(acts))
            guard = cmp() if rng.random() < 0.5 else {"op": "∧", "left": cmp(), "right": "f"
                                                      if rng.random() < 0.5 else {"op": "¬", "exp": "f"}}
            dests = []
            probs = [1.0] if rng.random() < 0.4 else [0.25, 0.75]
            for p in probs:
                assigns = [{"ref": x, "value": str(rng.choice([
                    "min", "max"])) == "min" and {"op": "min", "left": {"op": "+", "left": x, "right": 1},
                                                   "right": hi} or {"op": "max", "left": {
                                                       "op": "-", "left": x, "right": 1}, "right": 0}}]
                if act is None and rng.random() < 0.5:      # the globals: silent edges only
                    assigns.append({"ref": "g", "value": {"op": "%", "left": {"op": "+", "left": x,
                                                                               "right": "g"}, "right": 4},
                                    "index": int(rng.integers(0, 2))})
                    assigns.append({"ref": "f", "value": {"op": "¬", "exp": "f"}})
                if rng.random() < 0.3:                      # y sees the new x (index 1)
                    assigns[0]["index"] = 0
                    assigns.append({"ref": "y", "value": {"op": "min", "left": x, "right": 1},
                                    "index": 1})
                dests.append({"location": f"l{int(rng.integers(0, n_loc))}",
                              "probability": {"exp": p}, "assignments": assigns})
            e = {"location": f"l{int(rng.integers(0, n_loc))}", "guard": {"exp": guard},
                 "destinations": dests}
            if act is not None:
                e["action"] = act
            edges.append(e)
        locs = [{"name": f"l{i}"} for i in range(n_loc)]
        if k == 0:
            locs[0]["transient-values"] = [{"ref": "t", "value": {"op": "=", "left": x, "right": hi}}]
        automata.append({"name": f"A{k}", "locations": locs, "initial-locations": ["l0"],
                         "variables": [_int("x", 0, hi, 0), _int("y", 0, 1, 0)], "edges": edges})
    syncs = []
    for act in acts:
        if rng.random() < 0.8:
            vec = [act if rng.random() < 0.7 else None for _ in range(n_aut)]
            if any(vec):
                syncs.append({"synchronise": vec, "result": act})
    doc = _model(automata, [_int("g", 0, 3, 0), {"name": "f", "type": "bool", "initial-value": False},
                            {"name": "t", "type": "bool", "transient": True, "initial-value": False}],
                 syncs=syncs, actions=acts)
    if rng.random() < 0.3:
        doc["type"] = "dtmc"
    if rng.random() < 0.3:
        del doc["variables"][0]["initial-value"]
        doc["restrict-initial"] = {"exp": {"op": "≤", "left": "g", "right": 1}}
    return doc


@pytest.mark.parametrize("seed", [pytest.param(s, marks=[pytest.mark.slow] if s >= 15 else [])
                                  for s in range(215)])
def test_random_jani_models_build_as_storm(tmp_path, seed):
    pytest.importorskip("stormpy")
    from jani_storm import storm_jani

    doc = random_jani(seed)
    path = tmp_path / "r.jani"
    path.write_text(json.dumps(doc))
    _assert_as_storm(read_jani(path), storm_jani(path)[0], doc)


def _assert_as_storm(ours, storm, doc) -> None:
    """*ours* has Storm's sizes, initial states and label counts (*doc*: the JANI model)."""
    assert (ours.n_states, ours.n_choices, ours.n_transitions, len(ours.initial_states)) == (
        storm.nr_states, storm.nr_choices, storm.nr_transitions, len(storm.initial_states)), \
        json.dumps(doc)
    for lab in storm.labeling.get_labels():
        assert int(ours.labels[lab].sum()) == storm.labeling.get_states(lab).get_number_of_set_bits(), lab


def random_shared_jani(seed: int) -> dict:
    """:func:`random_jani` with more synchronisation vectors: each vector again with one
    entry changed (to ``null`` or another action of that automaton), under a random
    result, so that edges take part in several vectors with other participants."""
    rng = np.random.default_rng(10_000 + seed)
    doc = random_jani(seed)
    n_aut = len(doc["automata"])
    extra = []
    for s in doc["system"].get("syncs", []):
        for _ in range(int(rng.integers(1, 3))):      # the vector with one entry changed
            vec = list(s["synchronise"])
            k = int(rng.integers(0, n_aut))
            own = sorted({e["action"] for e in doc["automata"][k]["edges"] if "action" in e})
            vec[k] = None if not own or vec[k] is not None and rng.random() < 0.5 else \
                str(rng.choice(own))
            if any(vec):
                extra.append({"synchronise": vec, "result": str(rng.choice(["a", "b", "c"]))})
    doc["system"]["syncs"] = doc["system"].get("syncs", []) + extra
    return doc


@pytest.mark.parametrize("seed", [pytest.param(s, marks=[pytest.mark.slow] if s >= 15 else [])
                                  for s in range(215)])
def test_edges_in_several_vectors_build_as_storm(tmp_path, seed):
    """An edge in several vectors is one command of the generator (evaluated once per
    batch, combined per vector): the model equals the build with one command per copy
    (the PRISM program's generator), array for array, and Storm's sizes."""
    from ltlmdp.prism.builder import build as build_program

    doc = random_shared_jani(seed)
    program = parse_program(doc, source="r.jani")
    ours = build_jani(program)[0]
    copies = build_program(program)[0]
    for arr in ("row_starts", "indptr", "succ", "prob", "initial_states"):
        assert np.array_equal(getattr(ours, arr), getattr(copies, arr)), (arr, json.dumps(doc))
    pytest.importorskip("stormpy")
    from jani_storm import storm_jani

    path = tmp_path / "r.jani"
    path.write_text(json.dumps(doc))
    _assert_as_storm(ours, storm_jani(path)[0], doc)


# ------------------------------------------------------- property translation
def _props_doc(*exprs):
    return {"constants": [{"name": "K", "type": "int", "value": 3}],
            "variables": [{"name": "x", "type": "int"},
                          {"name": "goal", "type": "bool", "transient": True},
                          {"name": "r", "type": "real", "transient": True}],
            "properties": [{"name": f"p{i}", "expression": e} for i, e in enumerate(exprs)]}


def _texts(*exprs):
    from ltlmdp.jani.properties import properties_of

    return [p.text for p in properties_of(_props_doc(*exprs), source="m.jani").properties]


def test_properties_translate_to_prism_properties():
    init = {"op": "initial"}
    got = _texts(
        {"op": "filter", "fun": "values", "states": init, "values": {
            "op": "Pmax", "exp": {"op": "U", "left": True, "right": "goal", "step-bounds": {"upper": "K"}}}},
        {"op": "≥", "left": {"op": "Pmin", "exp": {"op": "F", "exp": "goal"}}, "right": 0.5},
        {"op": "<", "left": 0.25, "right": {"op": "Pmax", "exp": {"op": "G", "exp": {
            "op": "¬", "exp": "goal"}}}},
        {"op": "filter", "fun": "∀", "states": {"op": "deadlock"}, "values": {
            "op": "≤", "left": "x", "right": 2}},
        {"op": "filter", "fun": "max", "states": init, "values": {
            "op": "Pmax", "exp": {"op": "U", "left": {"op": "<", "left": "x", "right": 2},
                                  "right": "goal", "step-bounds": {"lower": 1, "upper": 4}}}},
    )
    assert got == ['Pmax=? [ true U<=K "goal" ]', 'P>=0.5 [ F "goal" ]', 'P>0.25 [ G !"goal" ]',
                   'filter(forall, x <= 2, "deadlock")',
                   'filter(max, Pmax=? [ x < 2 U[1,4] "goal" ], "init")']


def test_unsupported_property_kinds_are_named():
    from ltlmdp.jani.properties import properties_of

    init = {"op": "initial"}
    pf = properties_of(_props_doc(
        {"op": "filter", "fun": "values", "states": init, "values": {
            "op": "Emin", "exp": "r", "accumulate": ["steps"], "step-instant": 3}},
        {"op": "filter", "fun": "values", "states": init, "values": {
            "op": "Pmax", "exp": {"op": "U", "left": True, "right": "goal",
                                  "time-bounds": {"upper": 2}}}},
        {"op": "filter", "fun": "values", "states": init, "values": {
            "op": "Pmax", "exp": {"op": "U", "left": True, "right": "goal", "reward-bounds": [
                {"exp": "r", "accumulate": ["steps"], "bounds": {"upper": 3, "lower": 1}}]}}},
        {"op": "filter", "fun": "values", "states": init, "values": {
            "op": "Emax", "exp": {"op": "*", "left": 2, "right": "r"}, "accumulate": ["steps"],
            "reach": "goal"}},
    ), source="m.jani")
    whats = [p.expr.what for p in pf.properties]
    assert whats == ["expected rewards at a step instant", "time-bounded operators (time-bounds)",
                     'a reward interval (both "lower" and "upper")',
                     "an expected value of an expression other than a transient numeric variable "
                     "(a reward structure)"]


def test_expected_values_and_long_run_averages_are_prisms_reward_operators():
    from ltlmdp.jani.properties import properties_of

    init = {"op": "initial"}
    pf = properties_of(_props_doc(
        {"op": "filter", "fun": "values", "states": init, "values": {
            "op": "Emin", "exp": "r", "accumulate": ["steps"], "reach": "goal"}},
        {"op": "filter", "fun": "values", "states": init, "values": {
            "op": "Emax", "exp": "r", "accumulate": ["steps", "exit"]}},
        {"op": "filter", "fun": "values", "states": init, "values": {"op": "Smax", "exp": "goal"}},
        {"op": "filter", "fun": "values", "states": init, "values": {
            "op": "Smin", "exp": "r", "accumulate": ["steps"]}},
        {"op": "filter", "fun": "values", "states": init, "values": {
            "op": "Pmax", "exp": {"op": "F", "exp": "goal", "reward-bounds": [
                {"exp": "r", "accumulate": ["steps"], "bounds": {"upper": "K"}}]}}},
        {"op": "filter", "fun": "∀", "states": init, "values": {
            "op": "∃", "exp": {"op": "G", "exp": {"op": "F", "exp": "goal"}}}},
    ), source="m.jani")
    assert [p.text for p in pf.properties] == [
        'R{"r"}min=? [ F "goal" ]', 'R{"r"}max=? [ C ]', 'LRAmax=? [ "goal" ]', 'R{"r"}min=? [ S ]',
        'Pmax=? [ F^{rew{"r"}<=K} "goal" ]', 'filter(forall, E [ G F "goal" ], "init")']


def test_a_property_naming_an_unknown_identifier_is_an_error():
    from ltlmdp.jani.properties import properties_of

    with pytest.raises(JaniError, match=r"properties\[0\]\.expression\.values\.exp\.right: unknown "
                                        r"identifier 'gaol'; did you mean 'goal'\?"):
        properties_of(_props_doc({"op": "filter", "fun": "values", "states": {"op": "initial"},
                                  "values": {"op": "Pmax", "exp": {"op": "U", "left": True,
                                                                   "right": "gaol"}}}),
                      source="m.jani")


def test_action_rewards_on_synchronising_edges():
    # the edge of each automaton gives the choice's reward (their sum); two edges of the action
    # in one automaton with different rewards: refused (the action cannot tell them apart)
    def doc(two: bool):
        a_edges = [_edge({"op": "<", "left": "x", "right": 2}, [{"location": "l", "assignments": [
            {"ref": "x", "value": {"op": "+", "left": "x", "right": 1}}, {"ref": "r", "value": 3}]}], "a")]
        if two:
            a_edges.append(_edge({"op": "<", "left": "x", "right": 1}, [{"location": "l", "assignments": [
                {"ref": "x", "value": 2}]}], "a"))
        a = {"name": "A", "locations": [{"name": "l"}], "initial-locations": ["l"], "edges": a_edges}
        b = {"name": "B", "locations": [{"name": "l"}], "initial-locations": ["l"], "edges": [
            _edge(True, [{"location": "l", "assignments": [{"ref": "r2", "value": 1}]}], "a")]}
        return _model([a, b], [_int("x", 0, 2), {"name": "r", "type": "real", "transient": True,
                                                 "initial-value": 0},
                               {"name": "r2", "type": "real", "transient": True, "initial-value": 0}],
                      actions=["a"], syncs=[{"synchronise": ["a", "a"], "result": "a"}])

    m = _build(doc(False))
    assert m.action_rewards["r"].tolist() == [3.0, 3.0, 0.0]     # the last: the deadlock's loop
    assert m.action_rewards["r2"].tolist() == [1.0, 1.0, 0.0]
    with pytest.raises(JaniError, match=r"automata\[0\]\.edges\[1\]: the edges of automaton 'A' "
                                        r"with the synchronised action 'a' assign different action "
                                        r"rewards \(transient numeric variables r;"):
        _build(doc(True))


def test_convert_keeps_action_rewards_of_synchronised_actions(tmp_path):
    """example:robot.nm: two commands per action with action rewards; written as JANI, each
    choice gets its reward once (not once per edge whose guard holds)."""
    from ltlmdp.io import example_path
    from ltlmdp.jani.writer import write_jani
    from ltlmdp.prism import load_program

    src = example_path("robot.nm")
    ours = read_prism(src, {"N": "8"})
    write_jani(load_program(src, {"N": "8"}), tmp_path / "r.jani")
    back = read_jani(tmp_path / "r.jani")
    assert set(ours.action_rewards) == set(back.action_rewards) == {"moves"}
    assert np.array_equal(ours.action_rewards["moves"], back.action_rewards["moves"])
    assert ours.action_rewards["moves"].max() == 1.0
