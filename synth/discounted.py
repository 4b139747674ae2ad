"""The discounted-reward solvers, as synthesis uses them: LP, policy iteration, value
iteration (:func:`solve_discounted`) and their helpers.

The engine lives in :mod:`checker.discounted`, so that the checker answers PRISM's and
Storm's discounted rewards (``R{"r"}max=? [ Cdiscount=0.98 ]``) with the same code that
optimises the paper's per-pair discounted utility (:mod:`synth.rabin_reward`); this
module keeps synth's names for it.
"""

from checker.discounted import (
    DEFAULT_MAX_ITERATIONS,
    DEFAULT_TOL,
    EVALUATIONS,
    LP_AGREEMENT,
    LP_PDLP_MIN_STATES,
    LP_SOLVER_EXPANDER,
    LP_SOLVER_EXPANDER_SMALL,
    LP_SOLVER_PLANAR,
    LP_SOLVER_WARM,
    LP_START_SWEEPS,
    MAX_SCALE,
    METHODS,
    PI_LOOKAHEAD_SWEEPS,
    STATUSES,
    WARM_START_REL,
    DiscountedResult,
    LPReport,
    bellman_residual,
    check_discount,
    evaluate_policy,
    greedy_policy,
    lp_presolve,
    random_mdp,
    require_lp_agreement,
    solve_discounted,
    undecided_states,
)

__all__ = [
    "DiscountedResult",
    "METHODS",
    "STATUSES",
    "solve_discounted",
    "evaluate_policy",
    "greedy_policy",
    "bellman_residual",
    "random_mdp",
    "EVALUATIONS",
    "LPReport",
    "lp_presolve",
    "check_discount",
    "undecided_states",
    "require_lp_agreement",
    "LP_AGREEMENT",
    "DEFAULT_TOL",
    "DEFAULT_MAX_ITERATIONS",
    "MAX_SCALE",
    "WARM_START_REL",
    "PI_LOOKAHEAD_SWEEPS",
    "LP_START_SWEEPS",
    "LP_PDLP_MIN_STATES",
    "LP_SOLVER_PLANAR",
    "LP_SOLVER_EXPANDER",
    "LP_SOLVER_EXPANDER_SMALL",
    "LP_SOLVER_WARM",
]
