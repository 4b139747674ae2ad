"""The shared set from its PRISM sources, and the QComp models with their index.json constants.

- Every model of ``models/`` builds to exactly the sizes in ``manifest.json`` (Storm's
  full builds), and each manifest property, run on the PRISM file, equals
  ``pmax_exact`` within 1e-9 (an atom that is not in the model file is given as its
  PRISM expression in quotes).
- Every QComp model loads with the constants its ``index.json`` lists (those the
  model declares; the others belong to the property files), at least as large as
  the property-cut count of ``index.json``, and with Storm's full-build sizes. Small
  instances run in the normal suite, all up to 2 million states under ``-m slow``.
- The same for QComp's PRISM-language DTMCs (``qcomp-dtmc/``) up to 10^6 states; in
  the normal suite those of at most 20,000 states whose file is small enough to parse
  quickly (the oscillators files run to megabytes).
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import pytest

from checker import max_probability
from conftest import BENCHMARKS
from ltlmdp import build_product
from ltlmdp.automata.translate import translate
from ltlmdp.io import load_model
from ltlmdp.prism import parse_model

#: index.json state counts up to this are in the normal suite
FAST_STATES = 20_000
SLOW_STATES = 2_000_000
#: the DTMCs: up to this many states (index.json), and files of at most FAST_BYTES in the normal suite
DTMC_STATES = 1_000_000
FAST_BYTES = 200_000
#: left out: herman.19 has 524,288 states but 3^19 = 1.16e9 transitions (about 14 GB for its
#: matrix alone; Storm's build would need more)
DTMC_SKIP = {"herman.19.prism"}
#: left out: rabin.5's index.json count (157,464) is mcsta's of a cut build; its full build
#: has 27,381,358 states (Storm), past the default state limit
MDP_SKIP = {"rabin.5.prism"}


def _manifest() -> list[dict]:
    return json.loads((BENCHMARKS / "manifest.json").read_text())


def _formula(entry: dict) -> str:
    text = entry["ltl_spot"]
    for atom, info in entry["atoms"].items():
        if not info["in_model_file"]:
            text = text.replace(f'"{atom}"', f'"{info["expression"]}"')
    return text


@pytest.mark.parametrize("entry", _manifest(), ids=lambda e: e["name"])
def test_manifest_pair_from_the_prism_source(entry, bench_data):
    model = load_model(str(bench_data / entry["model"]))
    assert (model.n_states, model.n_choices, model.n_transitions) == (
        entry["states"], entry["choices"], entry["transitions"])
    assert int(model.labels["init"].sum()) == 1 and model.initial_states.tolist() == [0]
    aut = translate(_formula(entry))
    if any(len(p.inf) > 1 for p in aut.pairs):
        aut = aut.degeneralize()
    r = max_probability(build_product(model, aut))
    exact = Fraction(entry["pmax_exact"])
    assert abs(r.pmax - float(exact)) <= 1e-9, (r.pmax, entry["pmax_exact"])
    assert r.probability_one == (exact == 1)
    assert r.probability_zero == (exact == 0)


def test_an_atom_outside_the_model_file_is_an_expression(bench_data):
    entries = [e for e in _manifest() if any(not a["in_model_file"] for a in e["atoms"].values())]
    assert entries, "the manifest has atoms that are only PRISM expressions"
    assert all('"' + a["expression"] + '"' in _formula(e) for e in entries
               for a in e["atoms"].values() if not a["in_model_file"])


def _qcomp(folder: str = "qcomp", max_states: int = SLOW_STATES, max_bytes: float = float("inf"),
           skip: frozenset[str] | set[str] = frozenset()) -> list:
    root = BENCHMARKS / folder
    out = []
    for index in sorted(root.glob("*/index.json")):
        doc = json.loads(index.read_text(), parse_int=_int)
        for f in doc["files"]:
            src = [x for x in f["original-file"] if x.endswith((".prism", ".nm", ".pm"))][0]
            if src in skip or not (index.parent / src).exists():
                continue
            for opv in f.get("open-parameter-values", []) or [{}]:
                values = {v["name"]: v["value"] for v in opv.get("values", [])}
                n = min((s.get("number") for s in opv.get("states") or [{}]), key=lambda x: x or 0)
                if n is None or n > max_states:
                    continue   # no count given (ij.30, philosophers-mdp.10, ...: far too big)
                const = ",".join(f"{k}={v}" for k, v in values.items())
                fast = n <= FAST_STATES and (index.parent / src).stat().st_size <= max_bytes
                marks = [] if fast else [pytest.mark.slow]
                out.append(pytest.param(index.parent / src, values, n, marks=marks,
                                        id=f"{src}[{const}]"))
    return out


def _int(text: str):
    """JSON integers of any length (index.json's exact values have thousands of digits)."""
    return int(text) if len(text) < 4000 else float("inf")


def _model_constants(path: Path, values: dict) -> dict:
    """The listed values of the constants the model leaves undefined."""
    mf = parse_model(path.read_text(), source=str(path))
    undefined = {c.name for c in mf.constants if c.value is None}
    missing = undefined - set(values)
    assert not missing, f"index.json gives no value for {sorted(missing)}"
    return {k: str(v).lower() if isinstance(v, bool) else str(v)
            for k, v in values.items() if k in undefined}


@pytest.mark.parametrize("path, values, cut_states", _qcomp(skip=MDP_SKIP) + _qcomp(
    "qcomp-dtmc", DTMC_STATES, FAST_BYTES, DTMC_SKIP))
def test_qcomp_models_load_with_their_constants(path, values, cut_states, bench_data):
    consts = _model_constants(path, values)
    model = load_model(str(path), constants=consts)
    assert model.n_states >= cut_states      # index.json counts a property-cut model
    try:
        import stormpy
    except ImportError:
        return
    prog = stormpy.parse_prism_program(str(path))
    if consts:
        prog = stormpy.instantiate_constants(prog, ",".join(f"{k}={v}" for k, v in consts.items()))[0]
    storm = stormpy.build_model(prog)
    assert (model.n_states, model.n_choices, model.n_transitions) == (
        storm.nr_states, storm.nr_choices, storm.nr_transitions)
