"""Reward structures as the PRISM builder hands them to the checker: every structure's
state and action rewards under its own name, in declaration order.

(Found by the reward checker, branch ``rewards``: with a structure of state rewards only
declared before one with action rewards, the action rewards were filed under the wrong
name, or lost: PRISM's ``mdps/rewards/total-reward-1.nm`` and QComp's
resource-gathering. The builder is being rewritten (branch ``builder``); this test
states what the rewrite must give.)"""

from __future__ import annotations

import numpy as np

from ltlmdp.prism import read_prism

MODEL = """mdp
module M
  s : [0..1] init 0;
  [a] s=0 -> 1:(s'=0);
  [b] s=0 -> 1:(s'=1);
  [a] s=1 -> 1:(s'=1);
endmodule
rewards "steps" true : 1; endrewards
rewards "a_at_0" [a] s=0 : 2; endrewards
rewards "both" s=1 : 5; [b] true : 3; endrewards
rewards "empty" endrewards
"""


def test_action_rewards_are_those_of_their_own_structure(tmp_path):
    f = tmp_path / "m.nm"
    f.write_text(MODEL)
    m = read_prism(f)
    assert m.reward_structures == ("steps", "a_at_0", "both", "empty")
    names = [m.action_names[a] for a in m.choice_action]
    state = m.choice_state
    want_a = np.array([2.0 if (n == "a" and s == 0) else 0.0 for n, s in zip(names, state)])
    want_b = np.array([3.0 if n == "b" else 0.0 for n in names])
    assert np.array_equal(m.action_rewards["a_at_0"], want_a)
    assert np.array_equal(m.action_rewards["both"], want_b)
    assert "steps" not in m.action_rewards or not m.action_rewards["steps"].any()
    assert np.array_equal(m.state_rewards["steps"], np.ones(m.n_states))
    assert np.array_equal(m.state_rewards["both"], np.where(m.valuations.column("s") == 1, 5.0, 0.0))
