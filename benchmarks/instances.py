"""Named benchmark instances, written as DRN files that every tool reads.

- ``grid-N``: the paper's gridworld dynamics on an N x N grid with its layout
  scaled (:func:`ltlmdp.models.gridworld.gridworld`), spec ``GF A & GF B & G !C``.
- ``random-N``: a seeded random labelled MDP with absorbing traps, so that
  Pmax is fractional, spec ``GF a & G !b``.
- ``gridworld-5``: the paper's 5x5 case study.
- ``traffic``: the paper's traffic case study (when ``ltlmdp.models.traffic`` builds it).
- ``shared/<name>``: the public reference set in ``../shared/benchmarks`` with its
  exact answers.
"""

from __future__ import annotations

import gzip
import importlib.util
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from ltlmdp.mdp import MDP

__all__ = ["Instance", "build_instances", "random_labelled_mdp", "have_stormpy", "have_mdptoolbox"]

ROOT = Path(__file__).resolve().parent.parent
SHARED = Path(os.environ.get("LTLMDP_SHARED", ROOT.parent / "shared")) / "benchmarks"

GRID_SPEC = "GF A & GF B & G !C"
GRID_STORM = 'Pmax=? [ (G (F "A")) & (G (F "B")) & (G !"C") ]'
RANDOM_SPEC = "GF a & G !b"
RANDOM_STORM = 'Pmax=? [ (G (F "a")) & (G !"b") ]'


@dataclass
class Instance:
    name: str
    kind: str  # "scaling", "random", "case", "shared"
    path: Path
    ltl: str
    storm_property: str | None
    states: int
    product_hint: int  # MDP states x a small automaton; exact product size comes from the tools
    exact: float | None = None
    synth: bool = True


def have_stormpy() -> bool:
    return importlib.util.find_spec("stormpy") is not None


def have_mdptoolbox() -> bool:
    return importlib.util.find_spec("mdptoolbox") is not None


def random_labelled_mdp(n: int, *, rng: np.random.Generator | int = 0, actions: int = 4,
                        branching: int = 3, trap_fraction: float = 0.05) -> MDP:
    """A random MDP whose Pmax for ``GF a & G !b`` is fractional.

    A fraction of the states are absorbing traps: half labelled ``a``
    (good), the others ``b`` (bad). Every other state has *actions* choices,
    each with up to *branching* random successors plus one random good and one
    random bad trap, so every run is absorbed with probability one, every
    scheduler risks a bad trap, and Pmax, the best probability of being
    absorbed in a good trap, lies strictly between 0 and 1.
    """
    rng = np.random.default_rng(rng)
    n_traps = max(2, int(trap_fraction * n))
    traps = rng.choice(np.arange(1, n), size=n_traps, replace=False)
    is_trap = np.zeros(n, dtype=bool)
    is_trap[traps] = True
    good = np.zeros(n, dtype=bool)
    good[traps[: n_traps // 2]] = True
    counts = np.where(is_trap, 1, actions)
    row_starts = np.concatenate([[0], np.cumsum(counts)])
    nc = int(row_starts[-1])
    choice_state = np.repeat(np.arange(n), counts)
    trap_row = is_trap[choice_state]
    lens = np.where(trap_row, 1, rng.integers(1, branching + 1, size=nc) + 2)
    indptr = np.concatenate([[0], np.cumsum(lens)])
    succ = rng.integers(0, n, size=int(indptr[-1]))
    # the last two successors of every ordinary choice are a good and a bad trap;
    # a trap loops on itself
    ordinary = ~trap_row
    good_traps, bad_traps = traps[: n_traps // 2], traps[n_traps // 2:]
    succ[indptr[1:][ordinary] - 1] = rng.choice(good_traps, size=int(ordinary.sum()))
    succ[indptr[1:][ordinary] - 2] = rng.choice(bad_traps, size=int(ordinary.sum()))
    succ[indptr[:-1][trap_row]] = choice_state[trap_row]
    raw = rng.integers(1, 5, size=int(indptr[-1])).astype(float)
    # merge duplicate successors of a row so that each row lists a state once
    key = np.repeat(np.arange(nc), lens) * n + succ
    uniq, inv = np.unique(key, return_inverse=True)
    w = np.bincount(inv, weights=raw)
    row = uniq // n
    lens = np.bincount(row, minlength=nc)
    indptr = np.concatenate([[0], np.cumsum(lens)])
    succ = uniq % n
    prob = w / np.repeat(np.add.reduceat(w, indptr[:-1]), lens)
    names = ["n", "e", "s", "w"][:actions] + [f"a{i}" for i in range(4, actions)]
    acts = [names[i] for i in (np.arange(nc) - row_starts[choice_state])]
    return MDP.from_arrays(row_starts, indptr, succ, prob, actions=acts,
                           labels={"a": good, "b": is_trap & ~good}, initial=0)


def _write(model: MDP, path: Path) -> None:
    from ltlmdp.io import save_model

    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists():
        save_model(model, path)


def build_instances(folder: Path, *, quick: bool, only: str | None = None,
                    log: Callable[[str], None] = lambda m: None) -> list[Instance]:
    from ltlmdp.models.gridworld import gridworld

    out: list[Instance] = []
    sizes = (10, 30) if quick else (10, 30, 100, 200, 300, 500, 650)
    for n in sizes:
        name = f"grid-{n}"
        if only and only not in name:
            continue
        log(f"writing {name}")
        m = gridworld(n)
        p = folder / f"{name}.drn"
        _write(m, p)
        out.append(Instance(name, "scaling", p, GRID_SPEC, GRID_STORM, m.n_states, 4 * m.n_states))
    for n in ((1_000,) if quick else (1_000, 10_000, 50_000)):
        name = f"random-{n}"
        if only and only not in name:
            continue
        log(f"writing {name}")
        m = random_labelled_mdp(n, rng=n)
        p = folder / f"{name}.drn"
        _write(m, p)
        out.append(Instance(name, "random", p, RANDOM_SPEC, RANDOM_STORM, m.n_states, 3 * m.n_states))
    if not only or "gridworld-5" in only:
        m = gridworld(5)
        p = folder / "gridworld-5.drn"
        _write(m, p)
        out.append(Instance("gridworld-5", "case", p, GRID_SPEC, GRID_STORM, 25, 100))
    if not only or "traffic" in only:
        from ltlmdp.models import traffic

        log("building the traffic abstraction")
        m = traffic.abstract_mdp(traffic.TRUE_PARAMS)
        p = folder / "traffic.drn"
        _write(m, p)
        # no Storm run: its property parser rejects labels such as "x1<=30", and with them
        # renamed to identifiers Storm 2.0 still fails on this spec ("The acceptance given
        # by the Acceptance and by the acc-name headers do not match syntactically" for
        # Spot's Fin(0) & Inf(1) & Inf(2))
        out.append(Instance("traffic", "case", p, traffic.SPEC, None, m.n_states, 17 * m.n_states))
    manifest = SHARED / "manifest.json"
    if manifest.exists():
        for e in json.loads(manifest.read_text()):
            name = f"shared/{e['name']}"
            if only and only not in name:
                continue
            if quick and e["states"] > 300:
                continue
            path = SHARED / e["drn"]
            if path.suffix == ".gz":  # Storm reads plain DRN only; both tools get the same file
                plain = folder / "shared" / path.with_suffix("").name
                if not plain.exists():
                    plain.parent.mkdir(parents=True, exist_ok=True)
                    with gzip.open(path, "rb") as src:
                        plain.write_bytes(src.read())
                path = plain
            out.append(Instance(
                name, "shared", path, e["ltl_spot"], e["drn_property"], e["states"],
                e["states"] * 4, exact=float(Fraction(e["pmax_exact"])),
                synth=e["states"] <= 30_000,
            ))
    return out
