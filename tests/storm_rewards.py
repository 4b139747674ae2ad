"""Random models with state and action rewards, written for Storm (DRN, exact fractions),
and Storm's exact answers at every state: the oracle of the long-run and reward-bounded
tests (``tests/test_longrun.py``, ``tests/test_reward_bounded.py``).

Every state of the DRN is an initial state, so that Storm (which answers only at the
initial states for some properties) gives the value at each of them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from fractions import Fraction

import numpy as np

from ltlmdp.mdp import MDP
from test_checker_common import model_from_choices

_DENOMS = (2, 3, 4, 5, 8)


@dataclass
class RewardModel:
    """A model, its exact choices, rewards and labels."""

    mdp: MDP
    choices: list              # per state: list of (action, {succ: Fraction})
    state_reward: np.ndarray   # per state (integers)
    action_reward: np.ndarray  # per choice (integers)
    labels: dict               # name -> bool mask
    dtmc: bool

    @property
    def choice_reward(self) -> np.ndarray:
        """State reward of the choice's state plus its action reward (PRISM's sum)."""
        return self.state_reward[self.mdp.choice_state] + self.action_reward

    def drn(self, *, as_mdp: bool = False) -> str:
        """DRN text; a DTMC as a DTMC, or (*as_mdp*) as an MDP of one choice per state."""
        n = len(self.choices)
        kind = "DTMC" if self.dtmc and not as_mdp else "MDP"
        lines = ["// written by the ltlmdp tests", f"@type: {kind}",
                 "@parameters", "", "@reward_models", "r", "@nr_states", str(n),
                 "@nr_choices", str(sum(len(c) for c in self.choices)), "@model"]
        c = 0
        for s, lst in enumerate(self.choices):
            labs = ["init"] + [a for a in sorted(self.labels) if self.labels[a][s]]
            lines.append(f"state {s} [{int(self.state_reward[s])}] " + " ".join(labs))
            for name, dist in lst:
                lines.append(f"\taction {name} [{int(self.action_reward[c])}]")
                c += 1
                for t in sorted(dist):
                    lines.append(f"\t\t{t} : {dist[t]}")
        return "\n".join(lines) + "\n"


def _split(rng, k: int) -> list[Fraction]:
    d = int(rng.choice(_DENOMS))
    if k == 1:
        return [Fraction(1)]
    parts = rng.integers(1, d + 1, size=k)
    tot = int(parts.sum())
    return [Fraction(int(p), tot) for p in parts]


def random_reward_model(rng: np.random.Generator, *, n: int | None = None, dtmc: bool = False,
                        max_choices: int = 3, max_succ: int = 3,
                        state_values=(0, 0, 1, 2), action_values=(0, 0, 1, 3),
                        labels=("a", "b"), label_p: float = 0.35,
                        absorbing_p: float = 0.15) -> RewardModel:
    """A random MDP (or DTMC) with integer state and action rewards and random labels;
    some states are absorbing (a self-loop), so that end components of every kind occur."""
    n = int(rng.integers(3, 11)) if n is None else n
    choices = []
    for s in range(n):
        if rng.random() < absorbing_p:
            choices.append([("stay", {s: Fraction(1)})])
            continue
        k = 1 if dtmc else int(rng.integers(1, max_choices + 1))
        lst = []
        for j in range(k):
            m = int(rng.integers(1, max_succ + 1))
            succ = rng.choice(n, size=min(m, n), replace=False)
            lst.append((f"a{j}", dict(zip((int(t) for t in succ), _split(rng, len(succ))))))
        choices.append(lst)
    lab = {}
    for a in labels:       # (every label holds somewhere: Storm knows no label that holds nowhere)
        mask = rng.random(n) < label_p
        mask[int(rng.integers(n))] = True
        lab[a] = mask
    mdp = model_from_choices(choices, lab)
    if dtmc:
        mdp = replace(mdp, kind="dtmc")
    sr = rng.choice(np.asarray(state_values), size=n).astype(np.int64)
    ar = rng.choice(np.asarray(action_values), size=mdp.n_choices).astype(np.int64)
    return RewardModel(mdp, choices, sr, ar, lab, dtmc)


def storm_values(tmp_path, model: RewardModel, prop: str, *, name: str = "m",
                 as_mdp: bool = False) -> list[Fraction]:
    """Storm's exact value of *prop* at every state of *model* (all states initial; a DTMC
    written as an MDP with *as_mdp*)."""
    import stormpy

    path = tmp_path / f"{name}.drn"
    path.write_text(model.drn(as_mdp=as_mdp))
    sm = stormpy.build_model_from_drn[stormpy.Rational](str(path))
    assert sm.nr_states == len(model.choices)
    props = stormpy.parse_properties(prop)
    res = stormpy.model_checking(sm, props[0], only_initial_states=True,
                                 environment=stormpy.environments.exact())
    return [Fraction(str(res.get_value(s))) for s in range(sm.nr_states)]


def unfolded_drn(model: RewardModel, left: np.ndarray, target: np.ndarray, bound: int,
                 relation: str) -> tuple[str, int]:
    """An oracle for reward-bounded until that does not use Storm's reward bounds: the
    model times the accumulated reward, capped (states ``(s, a)``, numbered
    ``s * levels + a``), with label ``l`` where *left* holds and ``g`` where *target*
    holds with an accumulated reward that meets the bound. ``P [ "l" U "g" ]`` from
    ``(s, 0)`` is the reward-bounded probability from ``s``. Returns the DRN text and the
    number of levels (all states initial, an MDP)."""
    if relation in ("<=", "<"):
        d = bound if relation == "<=" else bound - 1
        cap = max(d + 1, 0)

        def meets(a: int) -> bool:
            return a <= d
    else:
        need = bound if relation == ">=" else bound + 1
        cap = max(need, 0)

        def meets(a: int) -> bool:
            return a >= need
    levels = cap + 1
    rew = model.choice_reward
    lines = ["// unfolded by the ltlmdp tests", "@type: MDP", "@parameters", "", "@reward_models", "",
             "@nr_states", str(len(model.choices) * levels),
             "@nr_choices", str(sum(len(c) for c in model.choices) * levels), "@model"]
    for s, lst in enumerate(model.choices):
        first = int(model.mdp.row_starts[s])
        for a in range(levels):
            labs = ["init"] + (["l"] if left[s] else []) + (["g"] if target[s] and meets(a) else [])
            lines.append(f"state {s * levels + a} " + " ".join(labs))
            for j, (name, dist) in enumerate(lst):
                a2 = min(a + int(rew[first + j]), cap)
                lines.append(f"\taction {name}")
                for t in sorted(dist):
                    lines.append(f"\t\t{t * levels + a2} : {dist[t]}")
    return "\n".join(lines) + "\n", levels


def storm_unfolded(tmp_path, model: RewardModel, left, target, bound: int, relation: str,
                   minimize: bool) -> list[Fraction]:
    """Storm's exact reward-bounded probability at every state, by :func:`unfolded_drn`
    (labels ``l`` and ``g`` that hold nowhere are written as ``false``)."""
    import stormpy

    text, levels = unfolded_drn(model, left, target, bound, relation)
    path = tmp_path / "unfolded.drn"
    path.write_text(text)
    sm = stormpy.build_model_from_drn[stormpy.Rational](str(path))
    lab = sm.labeling.get_labels()
    lf = '"l"' if "l" in lab else "false"
    gf = '"g"' if "g" in lab else "false"
    prop = f"P{'min' if minimize else 'max'}=? [ {lf} U {gf} ]"
    res = stormpy.model_checking(sm, stormpy.parse_properties(prop)[0],
                                 environment=stormpy.environments.exact())
    return [Fraction(str(res.get_value(s * levels))) for s in range(len(model.choices))]
