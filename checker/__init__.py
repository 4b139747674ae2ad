"""checker: graph analysis, maximal satisfaction probability and policy verification.

Graph analysis (:mod:`checker.graph`, no floating point):

- :func:`sccs` -- strongly connected components ``(n, labels)``
- :func:`sccs_within` -- SCCs of the transitions among a set of states
- :func:`bottom_sccs` -- SCCs and which of them are bottom
- :func:`mec_decomposition` -- maximal end components inside a restriction mask
- :func:`attractor_distance` -- graph distance to a target along allowed choices
- :func:`can_reach` -- backward reachability along allowed choices
- :func:`reachable` -- forward reachability from a state along allowed choices
- :func:`prob0a`, :func:`prob0e`, :func:`prob1e`, :func:`prob1a` -- probability-0 / -1 sets
- :func:`prob01` -- the probability-0 and -1 sets of a maximum or a minimum

Reachability (:mod:`checker.reach`, the engine every probability goes through):

- :func:`reachability` -- Pmax or Pmin of reaching a set: prob0/prob1 by graph, then
  policy iteration, topological (component by component) or interval iteration, bounds
- :func:`max_reachability` -- the maximum with its optimal policy

Rewards on the same engine:

- :func:`long_run_average` (:mod:`checker.longrun`) -- long-run average reward and
  steady-state probabilities of a Markov chain, or their maximum / minimum on an MDP
- :func:`reward_bounded_reachability` (:mod:`checker.reward_bounded`) -- Storm's
  reward-bounded until (``F^{rew<=d}``, ``F^{rew>=B}``) by the epoch unfolding

The automaton of an LTL formula (:mod:`checker.automaton`, one rule for every caller):

- :func:`choose_automaton` -- the automaton to build the product from, and the candidates

Maximal probability of an LTL formula (:mod:`checker.maxprob`):

- :func:`accepting_ecs` -- accepting MECs of every (generalized) Rabin pair
- :func:`max_probability` -- Pmax of the product's Rabin condition, bounds, optimal policy
- :func:`min_probability` -- Pmin(φ) = 1 - Pmax(¬φ)
- :func:`expected_steps` -- expected steps of a policy until it enters a set

Policies (:mod:`checker.policies`: kinds, file format, readers and writers) and
verification (:mod:`checker.verify`):

- :class:`MemorylessPolicy`, :class:`FiniteMemoryController` -- policies of the MDP
- :func:`controller_from_product_policy` -- a product policy as a controller with automaton memory
- :func:`read_policy`, :func:`write_policy`, :func:`policy_to_json`, :func:`policy_from_json` -- JSON
  (and, by extension, the array files of :func:`read_array_policy`)
- policies from RL code (:mod:`checker.policies.kinds`): :class:`LocalActions`,
  :class:`StochasticPolicy`, :class:`QTable` (greedy or softmax), a callable
  ``policy(mdp_state, automaton_state)``, :class:`ProductController` (memory
  updated on product states); :func:`read_array_policy` (.npy, .npz, .csv),
  :func:`save_policy_npz` (:mod:`checker.policies.readwrite`)
- :func:`verify_policy` -- induced chain, BSCCs, exact probability, certificate (and with
  ``reward=`` the policy's expected reward)
- :func:`policy_reward`, :func:`induced_model` -- a policy's expected reward
  (:class:`ModelReward` of a reward structure, :class:`ProductReturn` of a reward per product
  state), the induced chain as a model of kind ``"dtmc"`` (:class:`InducedChain`)
- :func:`recheck_certificate` -- re-check a certificate from model, automaton and policy
- :func:`require_recheck`, :func:`require_within_pmax` -- the same checks raising
  :class:`~ltlmdp.errors.InconsistencyError` (exit code 3 in the CLI) on a contradiction

PRISM properties (:mod:`checker.props`, imported on first use: it loads the PRISM
front end):

- :func:`check_properties` -- check resolved properties of a property file on a model
- :class:`PropertyResult` -- the outcome of one property (value, bounds, error)
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

from checker.automaton import AutomatonChoice, choose_automaton
from checker.graph import (
    MECDecomposition,
    attractor_distance,
    bottom_sccs,
    can_reach,
    mec_decomposition,
    prob0a,
    prob0e,
    prob1a,
    prob01,
    prob1e,
    reachable,
    sccs,
    sccs_within,
    state_graph,
)
from checker.maxprob import (
    AcceptingECs,
    MaxProbResult,
    accepting_ecs,
    expected_steps,
    max_probability,
    min_probability,
)
from checker.reach import ReachResult, max_reachability, reachability
from checker.longrun import long_run_average
from checker.reward_bounded import reward_bounded_reachability
from checker.policies.kinds import (
    FiniteMemoryController,
    LocalActions,
    MemorylessPolicy,
    ProductController,
    QTable,
    StochasticPolicy,
    controller_from_product_policy,
)
from checker.policies.readwrite import (
    policy_from_json,
    policy_to_json,
    read_array_policy,
    read_policy,
    save_policy_npz,
    write_policy,
)
from checker.verify import (
    Certificate,
    InducedChain,
    ModelReward,
    ProductReturn,
    RewardResult,
    Verification,
    induced_model,
    policy_reward,
    recheck_certificate,
    require_recheck,
    require_within_pmax,
    verify_policy,
)

__all__ = [
    "MECDecomposition", "attractor_distance", "bottom_sccs", "can_reach", "mec_decomposition",
    "prob0a", "prob0e", "prob01", "prob1a", "prob1e", "reachable", "sccs", "sccs_within",
    "state_graph",
    "ReachResult", "max_reachability", "reachability", "AutomatonChoice", "choose_automaton",
    "long_run_average", "reward_bounded_reachability",
    "AcceptingECs", "MaxProbResult", "accepting_ecs", "expected_steps",
    "max_probability", "min_probability",
    "FiniteMemoryController", "MemorylessPolicy", "controller_from_product_policy",
    "policy_from_json", "policy_to_json", "read_policy", "write_policy",
    "Certificate", "Verification", "recheck_certificate", "require_recheck", "require_within_pmax",
    "verify_policy", "InducedChain", "ModelReward", "ProductReturn", "RewardResult",
    "induced_model", "policy_reward",
    "LocalActions", "ProductController", "QTable", "StochasticPolicy", "read_array_policy",
    "save_policy_npz",
    "check_properties", "PropertyResult",
]

#: names imported on first use, and their modules (checker.props loads the PRISM front end,
#: which ``import checker`` does not need)
_LAZY = {"check_properties": "checker.props", "PropertyResult": "checker.props"}

if TYPE_CHECKING:
    from checker.props import PropertyResult, check_properties


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'checker' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
