"""The model's index arrays are int32 when their values fit, and nothing wraps around.

``row_starts``, ``indptr`` and ``succ`` (and the product's) are int32 below
``ltlmdp.mdp.INT32_INDEX_LIMIT`` and int64 above. numpy keeps ``int32 * int`` in
int32 (NEP 50), so every key or offset computed from them that can pass 2**31 must be
promoted first; these tests hit those computations with values past 2**31 on models
small enough to build (or on the helpers directly where a model that large cannot be
allocated).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ltlmdp.automata import translate
from ltlmdp.automata.rabin import RabinAutomaton
from ltlmdp.errors import ModelError
from ltlmdp.io import example_path, load_model, read_drn, read_json, read_prism_explicit
from ltlmdp.io import write_drn, write_json, write_prism_explicit
from ltlmdp.mdp import INT32_INDEX_LIMIT, MDP, index_dtype
from ltlmdp.product import _pair_graph_indptr, build_product, pair_keys

INDEX_ARRAYS = ("row_starts", "indptr", "succ")


def dtypes(m: MDP) -> tuple:
    return tuple(getattr(m, a).dtype for a in INDEX_ARRAYS)


def as_int64(m: MDP) -> MDP:
    """*m* with int64 index arrays (what every model had before)."""
    kw = {a: getattr(m, a).astype(np.int64) for a in INDEX_ARRAYS}
    return dataclasses.replace(m, **kw)


# ----------------------------------------------------------- the type chosen
@pytest.mark.parametrize("bound, want", [
    (0, np.int32), (1, np.int32), (2 ** 31 - 2, np.int32),
    (2 ** 31 - 1, np.int64), (2 ** 31, np.int64), (2 ** 40, np.int64)])
def test_index_dtype_is_int32_up_to_the_limit_and_int64_past_it(bound, want):
    assert index_dtype(bound) is want
    if want is np.int32:   # every value 0..bound, and bound + 1 (a length), fits
        assert bound + 1 <= np.iinfo(np.int32).max


def test_from_arrays_keeps_int32_input_without_a_copy_and_narrows_int64():
    rs, ip = np.array([0, 1, 2], np.int32), np.array([0, 2, 3], np.int32)
    sc = np.array([0, 1, 1], np.int32)
    m = MDP.from_arrays(rs, ip, sc, [0.5, 0.5, 1.0])
    assert dtypes(m) == (np.int32,) * 3
    assert np.shares_memory(m.succ, sc) and np.shares_memory(m.indptr, ip)
    m64 = MDP.from_arrays(rs.astype(np.int64), ip.astype(np.int64), sc.astype(np.int64),
                          [0.5, 0.5, 1.0])
    assert dtypes(m64) == (np.int32,) * 3 and m64.same_as(m)
    assert dtypes(MDP.from_arrays([0, 1, 2], [0, 2, 3], [0, 1, 1], [0.5, 0.5, 1.0])) == (np.int32,) * 3


@pytest.mark.parametrize("field, bad", [("succ", 2 ** 32 + 1), ("succ", -(2 ** 32) + 1),
                                        ("indptr", 2 ** 32 + 2), ("row_starts", 2 ** 32 + 1)])
def test_values_past_int32_are_reported_not_wrapped_around(field, bad):
    """An int64 value that wraps to a valid int32 one (2**32 + 1 -> 1) is still an error."""
    arrays = {"row_starts": np.array([0, 1, 2]), "indptr": np.array([0, 2, 3]),
              "succ": np.array([0, 1, 1])}
    arrays[field] = arrays[field].copy()
    arrays[field][1 if field != "succ" else 0] = bad
    with pytest.raises(ModelError):
        MDP.from_arrays(arrays["row_starts"], arrays["indptr"], arrays["succ"], [0.5, 0.5, 1.0])


def test_self_loops_and_dropped_zeros_keep_the_index_type():
    m = MDP.from_arrays([0, 1, 1, 2], [0, 3, 4], [0, 1, 2, 0], [0.5, 0.0, 0.5, 1.0],
                        deadlocks="selfloop")
    assert dtypes(m) == (np.int32,) * 3
    assert m.row_starts.tolist() == [0, 1, 2, 3] and m.indptr.tolist() == [0, 2, 3, 4]
    assert m.succ.tolist() == [0, 2, 1, 0] and m.deadlocks_fixed == (1,)


# ------------------------------------------------------- readers and builders
def test_every_reader_and_the_prism_builder_give_int32(tmp_path):
    drn = read_drn(example_path("grid5x5.drn"))
    assert dtypes(drn) == (np.int32,) * 3
    assert dtypes(read_json(example_path("grid5x5.json"))) == (np.int32,) * 3
    write_prism_explicit(drn, tmp_path / "g.tra")
    tra = read_prism_explicit(tmp_path / "g.tra")
    assert dtypes(tra) == (np.int32,) * 3 and tra.same_as(drn, names=False)
    for name, consts in (("robot.nm", {"N": 8}), ("dice.pm", None)):
        assert dtypes(load_model(example_path(name), constants=consts)) == (np.int32,) * 3, name


def test_the_prism_builder_buffer_widens_before_a_value_would_wrap():
    from ltlmdp.explore.index import IndexBuffer as _IndexBuffer

    b = _IndexBuffer(capacity=2)
    b.extend(np.array([0, 5]), 5)
    assert b.data.dtype == np.int32
    big = np.array([INT32_INDEX_LIMIT, INT32_INDEX_LIMIT + 1, 2 ** 33])
    b.extend(big, int(big[-1]))
    out = b.result()
    assert out.dtype == np.int64 and out.tolist() == [0, 5, *big.tolist()]


def test_the_product_is_int32_too_and_writers_and_policies_are_unchanged(tmp_path):
    from checker import max_probability
    from checker.policies.readwrite import policy_to_json

    m = read_drn(example_path("grid5x5.drn"))
    aut = translate('F "goal" & G !"trap"')
    prod = build_product(m, aut)
    assert dtypes(prod.mdp) == (np.int32,) * 3
    old = build_product(as_int64(m), aut)
    assert dtypes(old.mdp) == (np.int32,) * 3 and old.mdp.same_as(prod.mdp)
    # the files and the policy read the same from int32 and int64 arrays
    for writer, suffix in ((write_drn, "drn"), (write_json, "json"), (write_prism_explicit, "tra")):
        writer(m, tmp_path / f"a.{suffix}")
        writer(as_int64(m), tmp_path / f"b.{suffix}")
        assert (tmp_path / f"a.{suffix}").read_bytes() == (tmp_path / f"b.{suffix}").read_bytes()
    pol = max_probability(prod).policy
    assert pol.dtype == np.int64
    a = json.dumps(policy_to_json(pol, product=prod))
    b = json.dumps(policy_to_json(pol, product=dataclasses.replace(prod, mdp=as_int64(prod.mdp))))
    assert a == b


# ------------------------------------------------------- keys past 2**31
def test_pair_keys_are_int64_exact_on_int32_states_near_the_limit():
    s = np.array([0, 2 ** 31 - 2, 2 ** 31 - 3], dtype=np.int32)
    q = np.array([999, 999, 0], dtype=np.int32)
    got = pair_keys(s, q, 1000)
    assert got.dtype == np.int64
    assert got.tolist() == [int(a) * 1000 + int(b) for a, b in zip(s, q)]
    assert pair_keys(np.array([2 ** 31 - 2], np.int32), 3, 2 ** 20).tolist() == [
        (2 ** 31 - 2) * 2 ** 20 + 3]


def test_pair_graph_offsets_past_int32_on_int32_transition_starts():
    """Node ``q * n + s`` of the pair graph starts at ``q * n_t + t_start[s]``: past 2**31
    for q >= 1 here, although each term fits int32."""
    t_start = np.array([0, 7], dtype=np.int32)
    n_t = 2 ** 31 - 4
    got = _pair_graph_indptr(t_start, n_t, 2, np.int64)
    assert got.tolist() == [0, 7, n_t, n_t + 7, 2 * n_t]
    assert _pair_graph_indptr(t_start, 9, 3, np.int32).tolist() == [0, 7, 9, 16, 18, 25, 27]


def wide_star(n: int) -> MDP:
    """State 0 reaches every state in one step; every other state loops (int32 arrays)."""
    rs = np.arange(n + 1, dtype=np.int32)
    ip = np.concatenate([[0], np.arange(n, 2 * n, dtype=np.int32)]).astype(np.int32)
    succ = np.concatenate([np.arange(n), np.arange(1, n)]).astype(np.int32)
    prob = np.concatenate([np.full(n, 1.0 / n), np.ones(n - 1)])
    labels = {"a": np.arange(n) % 3 == 0}
    return MDP.from_arrays(rs, ip, succ, prob, labels=labels)


@pytest.mark.parametrize("shared", [False, True])
def test_bfs_product_with_keys_past_int32(shared):
    """``n_states * n_aut`` > 2**31: the successor keys ``s * nq + q`` of the high states
    need int64 (in int32 they wrap to negative numbers and the product comes out wrong).
    The automaton has 2**15 + 1 states, of which the run uses the last two or three; the
    breadth-first search touches only those pairs."""
    n = 2 ** 16
    nq = 2 ** 15 + 1
    assert n * nq > 2 ** 31
    m = wide_star(n)
    assert m.succ.dtype == np.int32
    hi, lo = nq - 1, nq - 2
    delta = np.zeros((nq, 2), dtype=np.int64)
    if shared:   # every state with one automaton state: the product is the model itself
        delta[:, :] = hi
    else:        # (0, hi) first, then (s, lo) for every s: n + 1 product states
        delta[0, :] = hi
        delta[hi, :] = lo
        delta[lo, :] = lo
    pairs = [(np.zeros(nq, dtype=bool), [np.arange(nq) == lo])]
    aut = RabinAutomaton.from_table(["a"], delta, 0, pairs)
    prod = build_product(m, aut, method="bfs")
    want = {(0, hi)} if not shared else set()
    want |= {(s, lo if not shared else hi) for s in range(n)}
    got = set(zip(prod.state_mdp.tolist(), prod.state_aut.tolist()))
    assert got == want and prod.n_states == len(want)
    assert prod.index(n - 1, lo if not shared else hi) >= 0
    assert dtypes(prod.mdp) == (np.int32,) * 3
    # every product transition goes where the model and the automaton say
    p_s, p_q = prod.state_mdp, prod.state_aut
    src = prod.mdp.transition_state
    t_model = prod.mdp.succ
    assert np.array_equal(p_q[t_model], delta[p_q[src], m.labels["a"][p_s[t_model]].astype(int)])


def test_rows_by_action_name_with_state_action_keys_past_int32():
    """A policy file names actions; its rows are found by keys ``state * n_actions +
    action``, past 2**31 here (2**16 states, 2**15 + 1 action names)."""
    from checker.policies.readwrite import _rows_by_name

    n, n_act = 2 ** 16, 2 ** 15 + 1
    rs = np.arange(n + 1, dtype=np.int32)
    m = MDP.from_arrays(rs, rs, rs[:-1], np.ones(n), actions=np.arange(n) % n_act,
                        action_names=[f"a{i}" for i in range(n_act)])
    assert m.choice_state.dtype == np.int32
    states = np.array([0, n - 1, n - 2], dtype=np.int64)
    entries = [{"action": f"a{int(s) % n_act}"} for s in states]
    assert _rows_by_name(m, states, entries).tolist() == states.tolist()
