"""synth: controller synthesis for MDPs with LTL specifications.

Discounted solvers (:mod:`synth.discounted`):

- :func:`solve_discounted` -- optimal discounted utility and policy: LP (Clarabel through cvxpy, or HiGHS's dual simplex), policy iteration, value iteration
- :func:`evaluate_policy` -- exact discounted utility of a stationary policy
- :func:`greedy_policy` -- greedy policy of a value vector, deterministic ties
- :func:`bellman_residual` -- ``||T U - U||_inf``
- :func:`random_mdp` -- seeded random sparse MDPs for tests and benchmarks
- :class:`DiscountedResult` -- the one frozen result type (values, policy, status, iterations, residual, seconds)

The paper's synthesis (:mod:`synth.rabin_reward`):

- :func:`rabin_rewards` -- the reward W^i of Rabin pair i over product states
- :func:`synthesize_pair` -- one pair's optimal policy, certified by :func:`checker.verify_policy`
- :func:`synthesize` -- every pair, certification, choice by certified probability, Theorem 1 search over (gamma, w_B), gap to Pmax
- :func:`synthesize_first_reaching` -- :func:`synthesize` on equivalent automata in turn until one reaches Pmax
- :func:`default_schedule` -- the default (gamma, w_B) search steps
- :class:`SynthesisResult`, :class:`PairResult`, :class:`SearchStep` -- frozen results

Learning (Algorithm 1) lives in :mod:`synth.env` and :mod:`synth.learning`,
the traffic case study in :mod:`synth.traffic_controllers`; import them from
their modules.
"""

from synth.discounted import (
    DiscountedResult,
    bellman_residual,
    evaluate_policy,
    greedy_policy,
    random_mdp,
    solve_discounted,
)
from synth.rabin_reward import (
    PairResult,
    SearchStep,
    SynthesisResult,
    default_schedule,
    rabin_rewards,
    synthesize,
    synthesize_first_reaching,
    synthesize_pair,
)

__all__ = [
    "DiscountedResult", "bellman_residual", "evaluate_policy", "greedy_policy", "random_mdp",
    "solve_discounted",
    "PairResult", "SearchStep", "SynthesisResult", "default_schedule", "rabin_rewards",
    "synthesize", "synthesize_first_reaching", "synthesize_pair",
]
