"""Model-free Q-learning on the product, three rewards, each policy certified exactly.

Beside the paper's Algorithm 1 (:mod:`synth.learning`, model-based), tabular
Q-learning with the model's probabilities used only to sample successors:

- ``"q-rabin"``: the paper's Rabin-weighted reward on the product (Sadigh et al.
  2014): in ``(s, q)`` the reward ``W(q)`` of pair *pair* (``w_good`` on G,
  ``w_bad`` on B), discount ``gamma``; entering a dead automaton state resets the
  automaton component (ResetRabinState, the MDP stays where it is), as Algorithm 1
  does. It has no guarantee (Theorem 1 of the paper does not hold; see the README).
- ``"q-limit-reach"``: the reduction of Hahn et al. (TACAS 2019) to reachability.
  The Rabin automaton becomes a limit-deterministic Büchi automaton: in *mode* 0
  the run follows the Rabin automaton and may at any time take the epsilon-move
  ``jump_i`` (an extra action) into mode ``i + 1``, where it commits to pair ``i``:
  entering a Fin_i state there rejects, and every time it enters an Inf_i state
  the episode ends with reward 1 with probability ``1 - zeta`` (otherwise it goes
  on). Undiscounted in the paper; learned with a discount just below 1 here
  (``gamma = 0.9999`` by default, see :func:`q_learn`). Optimal strategies of this
  reachability objective are optimal for the formula for every ``zeta`` close
  enough to 1 (Hahn et al., Theorem 1); the learner sees rewards only.
- ``"q-two-discount"``: the same automaton with the reward of Bozkurt et al.
  (ICRA 2020): leaving an accepting state (mode ``i + 1``, Inf_i) earns
  ``1 - gamma_b`` and discounts by ``gamma_b``, any other state earns 0 and
  discounts by ``gamma``; with ``gamma_b < gamma`` close to 1 the value
  approaches the satisfaction probability.

A rejecting or dead state ends an episode of the last two (value 0), and so
does the target of ``q-limit-reach``: that resets the automaton component and
the mode, and the MDP goes on from where it is (the paper's ResetRabinState, as
in Algorithm 1), so the learner explores the whole model instead of dying near
the initial state again and again. The end of a trial (``steps_per_episode``
steps) resets the whole environment to the initial state (``episode_reset=
"full"``, the default), so that an absorbing state does not end the exploration;
``"rabin"`` resets the automaton only there too. Jumps cost no simulation step.

The greedy policy of ``q-rabin`` is memoryless on the product
(:func:`synth.learning.product_policy` maps it); that of the other two remembers
its mode, so it is a :class:`checker.ProductController` of the product with
memory ``m`` = mode (``update[p, 0] = i + 1`` where the greedy action in mode 0 is
``jump_i``). Either way :class:`QCertifier` verifies it with
:func:`checker.verify_policy` on the plain product of the true model, under the
formula's own acceptance: the verdict is the probability that the learned policy
satisfies the formula, not a property of the learner's reward.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.sparse import csr_array
from scipy.sparse.csgraph import connected_components

from ltlmdp.automata.rabin import RabinAutomaton
from ltlmdp.errors import AutomatonError, ParameterError, PolicyError
from ltlmdp.mdp import MDP

from synth.discounted import check_discount

__all__ = ["Q_METHODS", "QLearningResult", "q_learn", "greedy_controller", "greedy_local",
           "QCertifier", "committed_live_states", "own_return"]

#: the model-free methods of this module
Q_METHODS = ("q-rabin", "q-limit-reach", "q-two-discount")


def committed_live_states(automaton: RabinAutomaton, pair: int) -> np.ndarray:
    """Automaton states from which a run that never enters Fin_i again can meet Inf_i infinitely
    often (a state of mode ``pair + 1`` that is not live can only reject), by graph."""
    p = automaton.pairs[pair]
    n = automaton.n_states
    src = np.repeat(np.arange(n), automaton.n_letters)
    dst = automaton.delta.ravel().astype(np.int64)
    keep = ~p.fin[src] & ~p.fin[dst]
    g = csr_array((np.ones(int(keep.sum())), (src[keep], dst[keep])), shape=(n, n))
    _, comp = connected_components(g, directed=True, connection="strong")
    size = np.bincount(comp, minlength=n)
    selfloop = np.zeros(n, dtype=bool)
    selfloop[src[keep & (src == dst)]] = True
    good = p.good
    ok = ((size[comp] > 1) | selfloop) & ~p.fin
    hit = np.zeros(comp.max() + 1, dtype=bool)
    hit[comp[ok & good]] = True
    live = ok & hit[comp]
    frontier = live.copy()
    while frontier.any():  # backward reachability inside Q \\ Fin_i
        nxt = (g @ frontier.astype(np.float64)) > 0
        frontier = nxt & ~live & ~p.fin
        live |= frontier
    return live


@dataclass(frozen=True, eq=False)
class QLearningResult:
    """What :func:`q_learn` returns.

    Attributes
    ----------
    method : str
    q : ndarray, shape (n_mdp * n_aut * modes, k + jumps)
        Q-values; row ``(s * n_aut + q) * modes + m``, columns the local actions
        (``k`` = the most any state has) and, with modes, one jump per pair
        (valid in mode 0 only).
    modes : int
        1 for ``q-rabin``; ``1 + number of pairs learned`` otherwise.
    pairs : tuple of int
        The Rabin pairs the modes commit to (mode ``j + 1`` is ``pairs[j]``).
    k : int
    steps, episodes, resets_violation, resets_periodic, resets_target : int
        Simulation steps; ends of an episode on a dead / rejecting state, at the
        end of a trial, at the reachability target (``q-limit-reach``).
    jumps : int
        Epsilon-moves taken.
    seconds : float
        Wall time of the loop (evaluations excluded).
    curve : tuple of (step, probability, probability_one)
    """

    method: str
    q: np.ndarray
    modes: int
    pairs: tuple[int, ...]
    k: int
    steps: int
    episodes: int
    resets_violation: int
    resets_periodic: int
    resets_target: int
    jumps: int
    seconds: float
    curve: tuple = field(default_factory=tuple)

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.seconds if self.seconds > 0 else float("inf")


def _valid_mask(counts: np.ndarray, nq: int, modes: int, k: int, jumps: int) -> np.ndarray:
    """(rows, k + jumps) mask of the valid actions of each learner state."""
    local = np.arange(k)[None, :] < np.repeat(counts, nq * modes)[:, None]
    jump = np.zeros((len(local), jumps), dtype=bool)
    if jumps:
        jump[np.arange(len(local)) % modes == 0] = True
    return np.concatenate([local, jump], axis=1)


def greedy_local(result: QLearningResult, model: MDP, n_aut: int) -> np.ndarray:
    """Greedy local action of every dense pair ``s * n_aut + q`` (``q-rabin``; first maximiser)."""
    counts = np.diff(model.row_starts)
    valid = _valid_mask(counts, n_aut, 1, result.k, 0)
    return np.argmax(np.where(valid, result.q, -np.inf), axis=1).astype(np.int64)


def greedy_controller(result: QLearningResult, product: Any) -> Any:
    """The greedy policy of a mode learner as a :class:`checker.ProductController`."""
    from checker import ProductController

    nq = product.automaton.n_states
    modes, k = result.modes, result.k
    counts = np.diff(product.model.row_starts)
    valid = _valid_mask(counts, nq, modes, k, modes - 1)
    best = np.argmax(np.where(valid, result.q, -np.inf), axis=1).astype(np.int64)
    rows = (product.state_mdp * nq + product.state_aut)[:, None] * modes + np.arange(modes)[None, :]
    act = best[rows]  # (n_product, modes)
    update = np.broadcast_to(np.arange(modes), act.shape).copy()
    jumped = act[:, 0] >= k
    update[:, 0] = np.where(jumped, act[:, 0] - k + 1, 0)
    choice = np.where(act < k, act, -1)
    return ProductController(0, update, choice)


def q_learn(
    model: MDP,
    automaton: RabinAutomaton,
    *,
    method: str = "q-limit-reach",
    pair: int | None = None,
    episodes: int = 600,
    steps_per_episode: int = 200,
    lr: float = 0.1,
    gamma: float | None = None,
    w_good: float = 500.0,
    w_bad: float = -500.0,
    zeta: float = 0.99,
    gamma_b: float = 0.99,
    explore: str = "random",
    epsilon: float = 0.1,
    initial_q: float = 0.0,
    episode_reset: str = "full",
    evaluate: Callable[[QLearningResult], tuple[float, bool]] | None = None,
    evaluate_every: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    progress_every: int = 1000,
    seed: int | None = None,
) -> QLearningResult:
    """Tabular Q-learning of *method* for ``episodes x steps_per_episode`` simulation steps.

    Parameters
    ----------
    model : MDP
        Simulated only: its probabilities give the sampled successors.
    automaton : RabinAutomaton
        Plain pairs (degeneralize first).
    method : "q-rabin", "q-limit-reach" or "q-two-discount"
    pair : int, optional
        ``q-rabin``: the pair whose weights are the reward (default 0). The mode
        learners commit to any pair by default, to *pair* only when given.
    lr : float
        Step size in (0, 1]: ``Q <- Q + lr (target - Q)``.
    gamma : float, optional
        Discount: default 0.98 (``q-rabin``), 0.9999 (``q-limit-reach``: the
        reduction is undiscounted, but with ``gamma = 1`` an action that stalls
        forever is worth as much as one that makes progress, so the greedy
        policy may stall; 1 is allowed), 0.9999 (``q-two-discount``, the
        discount of non-accepting states).
    zeta : float
        ``q-limit-reach``: probability of going on at an accepting state, in (0, 1).
    gamma_b : float
        ``q-two-discount``: discount of accepting states, in (0, gamma).
    explore : "random" or "epsilon"
        Uniform over the valid actions (the paper's f_exp), or epsilon-greedy.
    initial_q : float
        The initial Q-values.
    episode_reset : "full" or "rabin"
        What the end of a trial (every *steps_per_episode* steps) resets: the
        whole environment, to the initial state (default), or the automaton
        component and the mode only (the paper's ResetRabinState). The other
        ends of an episode (a dead or rejecting state, the target) always reset
        the automaton and the mode only.
    evaluate : callable, optional
        Maps the result so far to ``(probability, probability_one)`` (a
        :class:`QCertifier`); called every *evaluate_every* steps and at the end.
    seed : int, optional
    """
    if method not in Q_METHODS:
        raise ParameterError(f"method {method!r} (expected one of {', '.join(Q_METHODS)})")
    if automaton.is_generalized:
        raise AutomatonError("Q-learning needs plain Rabin pairs; degeneralize the automaton first")
    if automaton.n_pairs == 0:
        raise AutomatonError("the automaton has no Rabin pair: nothing to learn")
    if pair is not None and not 0 <= pair < automaton.n_pairs:
        raise AutomatonError(f"pair {pair} out of range (the automaton has {automaton.n_pairs})")
    if episode_reset not in ("rabin", "full"):
        raise ParameterError(f"episode_reset must be 'rabin' or 'full', not {episode_reset!r}")
    full_reset = episode_reset == "full"
    if explore not in ("random", "epsilon"):
        raise ParameterError(f"explore must be 'random' or 'epsilon' for Q-learning, not {explore!r}")
    if gamma is None:
        gamma = {"q-rabin": 0.98, "q-limit-reach": 0.9999, "q-two-discount": 0.9999}[method]
    if not 0.0 < lr <= 1.0:
        raise ParameterError(f"the step size must be in (0, 1], got {lr}")
    gamma = check_discount(gamma, closed=method != "q-rabin")
    if method == "q-limit-reach" and not 0.0 < zeta < 1.0:
        raise ParameterError(f"zeta must be in (0, 1), got {zeta}")
    if method == "q-two-discount" and not 0.0 < gamma_b < gamma:
        raise ParameterError(f"gamma_b must be in (0, gamma), got gamma_b={gamma_b}, gamma={gamma}")
    from synth.env import MDPSimulator, label_letters
    from synth.learning import automaton_weights, dead_automaton_states

    ldba = method != "q-rabin"
    pairs = (tuple(range(automaton.n_pairs)) if pair is None else (pair,)) if ldba else (pair or 0,)
    modes = 1 + len(pairs) if ldba else 1
    n_jump = modes - 1
    nq = automaton.n_states
    counts = np.diff(model.row_starts)
    k = int(counts.max(initial=1))
    width = k + n_jump
    n_rows = model.n_states * nq * modes
    q_tab = [float(initial_q)] * (n_rows * width)

    ss = np.random.SeedSequence(seed)
    env_seed, own = ss.spawn(2)
    sim = MDPSimulator(model, seed=int(env_seed.generate_state(1)[0]))
    sample = sim.sample_successor  # the simulator's seam: a successor of a choice row
    rng = np.random.default_rng(own)
    cb, kl = model.row_starts.tolist(), counts.tolist()
    block = 4096  # the learner's own numbers (exploration, q-limit-reach's coin), a block at a time
    numbers, ri = rng.random(block).tolist(), 0
    let = label_letters(model, automaton).tolist()
    delta = automaton.delta.tolist()
    q0, s0 = automaton.initial, int(model.initial)
    dead = dead_automaton_states(automaton).tolist()
    weights = automaton_weights(automaton, pairs[0], w_good, w_bad).tolist() if not ldba else None
    # per mode (index m >= 1): rejecting / accepting automaton states of its pair
    reject = [None] + [(automaton.pairs[i].fin | ~committed_live_states(automaton, i)).tolist() for i in pairs]
    accept = [None] + [(automaton.pairs[i].good & ~automaton.pairs[i].fin).tolist() for i in pairs]
    go_on = float(zeta)
    r_acc, g_acc = 1.0 - gamma_b, gamma_b
    use_eps = explore == "epsilon"
    eps = float(epsilon)
    total = int(episodes) * int(steps_per_episode)
    period = int(steps_per_episode)
    curve: list = []
    eval_seconds = 0.0
    res_v = res_p = res_t = n_jumps = 0

    def snapshot() -> QLearningResult:
        return QLearningResult(method, np.array(q_tab).reshape(n_rows, width), modes,
                               tuple(pairs), k, total, int(episodes), res_v, res_p, res_t, n_jumps, 0.0)

    def evaluate_now(step: int) -> None:
        nonlocal eval_seconds
        t0 = time.perf_counter()
        prob, one = evaluate(snapshot())
        curve.append((step, float(prob), bool(one)))
        eval_seconds += time.perf_counter() - t0

    jumps = [n_jump > 0] + [False] * n_jump  # the epsilon-moves, from mode 0 only

    def best(base: int, n_local: int, jump: bool, action: bool) -> Any:
        """The largest Q-value of a learner state (its row at *base*) over its valid
        actions -- the *n_local* local ones and, with *jump*, the epsilon-moves -- or with
        *action* the first action that has it."""
        a, v = 0, q_tab[base]
        for b in range(1, n_local):
            if q_tab[base + b] > v:
                a, v = b, q_tab[base + b]
        if jump:
            for b in range(k, width):
                if q_tab[base + b] > v:
                    a, v = b, q_tab[base + b]
        return a if action else v

    start = time.perf_counter()
    s, q, m = s0, delta[q0][let[s0]], 0
    step = 0
    while step < total:
        x = (s * nq + q) * modes + m
        base = x * width
        # --- explore: uniform over the valid actions, or epsilon-greedy
        if ri == block:
            numbers, ri = rng.random(block).tolist(), 0
        u = numbers[ri]
        ri += 1
        if use_eps and u >= eps:
            a = best(base, kl[s], jumps[m], True)
        else:
            if use_eps:
                if ri == block:
                    numbers, ri = rng.random(block).tolist(), 0
                u = numbers[ri]
                ri += 1
            j = int(u * (kl[s] + (n_jump if m == 0 else 0)))
            a = j if j < kl[s] else k + (j - kl[s])
        if a >= k:  # --- the epsilon-move jump_i: into mode i + 1, no simulation step
            m2 = a - k + 1
            old = q_tab[base + a]
            q_tab[base + a] = old + lr * (best((x + m2) * width, kl[s], False, False) - old)
            m = m2
            n_jumps += 1
            continue
        step += 1
        # --- sample
        s2 = sample(cb[s] + a)
        q2 = delta[q][let[s2]]
        # --- reward (and whether the episode ends)
        terminal = False
        violation = False
        if not ldba:  # the paper's reward: W of the state left, discount gamma
            r, disc = weights[q], gamma
            violation = dead[q2]
        else:
            r, disc = 0.0, gamma
            if m == 0:
                terminal = violation = dead[q2]
            elif reject[m][q2]:
                terminal = violation = True
            elif method == "q-limit-reach":
                if accept[m][q2]:
                    if ri == block:
                        numbers, ri = rng.random(block).tolist(), 0
                    if numbers[ri] >= go_on:
                        terminal, r = True, 1.0
                        res_t += 1
                    ri += 1
            elif accept[m][q]:  # q-two-discount: the state left is accepting
                r, disc = r_acc, g_acc
        # --- update
        old = q_tab[base + a]
        target = r if terminal else r + disc * best(((s2 * nq + q2) * modes + m) * width, kl[s2],
                                                    jumps[m], False)
        q_tab[base + a] = old + lr * (target - old)
        # --- schedule: the resets
        periodic = step % period == 0
        if periodic and full_reset:  # the end of a trial: back to the initial state
            s, q, m = s0, delta[q0][let[s0]], 0
            res_v += violation
            res_p += not (terminal or violation)
        elif terminal or violation or periodic:  # ResetRabinState: the MDP stays where it is
            s, q, m = s2, delta[q0][let[s2]], 0
            res_v += violation
            res_p += periodic and not (terminal or violation)
        else:
            s, q = s2, q2
        if evaluate is not None and evaluate_every and step % evaluate_every == 0 and step != total:
            evaluate_now(step)
        if progress is not None and (step % progress_every == 0 or step == total):
            progress(step, total)
    if evaluate is not None:
        evaluate_now(total)
    seconds = time.perf_counter() - start - eval_seconds
    out = snapshot()
    return QLearningResult(method, out.q, modes, tuple(pairs), k, total, int(episodes), res_v, res_p,
                           res_t, n_jumps, seconds, tuple(curve))


class QCertifier:
    """Verify the greedy policy of a Q-learner exactly on the true model.

    Calling it with a :class:`QLearningResult` returns ``(probability,
    probability_one)``; :meth:`policy` gives the policy verified (a product
    policy for ``q-rabin``, a :class:`checker.ProductController` otherwise) and
    :meth:`verify` the checker's Verification.
    """

    def __init__(self, model: MDP, automaton: RabinAutomaton, *, limit: int | None = None,
                 product: Any = None) -> None:
        from ltlmdp.product import DEFAULT_PRODUCT_LIMIT, build_product

        self.model = model
        self.product = product if product is not None else build_product(
            model, automaton, limit=DEFAULT_PRODUCT_LIMIT if limit is None else limit)

    def policy(self, result: QLearningResult) -> Any:
        from synth.learning import product_policy

        if result.modes == 1:
            return product_policy(greedy_local(result, self.model, self.product.automaton.n_states),
                                  self.product)
        return greedy_controller(result, self.product)

    def verify(self, result: QLearningResult) -> Any:
        from checker import verify_policy

        return verify_policy(self.product, self.policy(result))

    def __call__(self, result: QLearningResult) -> tuple[float, bool]:
        v = self.verify(result)
        return float(v.probability), bool(v.probability_one)


def own_return(method: str, product: Any, *, gamma: float, pair: int | None = None,
               pairs: tuple[int, ...] = (), w_good: float = 500.0, w_bad: float = -500.0,
               zeta: float = 0.99, gamma_b: float = 0.99) -> Any:
    """The learner's own discounted objective, on the plain *product* (no training resets),
    as a :class:`checker.ProductReturn` for :func:`checker.policy_reward` (``docs/learn.md``):

    - ``"algorithm1"``, ``"q-rabin"``: the paper's utility ``sum_t gamma^t W(x_t)`` of pair
      *pair* (``w_good`` on G, ``w_bad`` on B: the weight of the state left, from step 0);
    - ``"q-limit-reach"`` (memory: the mode, 0 and one per pair of *pairs*): entering an
      accepting state of the committed pair earns ``1 - zeta`` and the return goes on with
      discount ``gamma * zeta``, any other step discounts by ``gamma``;
    - ``"q-two-discount"``: leaving an accepting state of the committed pair earns
      ``1 - gamma_b`` and discounts by ``gamma_b``, any other state earns 0 and discounts by
      ``gamma``.

    For the mode learners a step into a rejecting state of the committed pair, or in mode 0
    into a dead automaton state, ends the return (the learner's episode ends there with
    value 0), each judged in the mode the step was taken in, as the learner does; a jump
    costs no step.
    """
    from checker import ProductReturn

    from synth.learning import automaton_weights, dead_automaton_states

    aut = product.automaton
    q = product.state_aut
    if method in ("algorithm1", "q-rabin"):
        w = automaton_weights(aut, 0 if pair is None else pair, w_good, w_bad)
        return ProductReturn(w[q], gamma, None, "left")
    if method not in ("q-limit-reach", "q-two-discount"):
        raise PolicyError(f"method {method!r} (expected algorithm1 or one of {', '.join(Q_METHODS)})")
    modes = 1 + len(pairs)
    acc = np.zeros((product.n_states, modes), dtype=bool)
    stop = np.zeros((product.n_states, modes), dtype=bool)
    stop[:, 0] = dead_automaton_states(aut)[q]
    for j, i in enumerate(pairs, 1):
        p = aut.pairs[i]
        acc[:, j] = (p.good & ~p.fin)[q]
        stop[:, j] = (p.fin | ~committed_live_states(aut, i))[q]
    if method == "q-limit-reach":
        return ProductReturn(np.where(acc, 1.0 - zeta, 0.0), np.where(acc, gamma * zeta, gamma),
                             stop, "entered")
    return ProductReturn(np.where(acc, 1.0 - gamma_b, 0.0), np.where(acc, gamma_b, gamma), stop,
                         "left")
