"""The explorer: the reachable states of any state generator, as an ordinary MDP.

- :func:`explore` -- the reachable model of a generator (:mod:`ltlmdp.explore.explorer`)
- :class:`StateGenerator` -- the protocol a model language implements (:mod:`ltlmdp.explore.interface`)
- :class:`Batch`, :class:`ChoiceBlock`, :class:`Expansion`, :class:`LenientFailure` -- what crosses the seam
- :class:`Encoding`, :class:`Variable` -- states as bit fields in 64-bit words (:mod:`ltlmdp.explore.encoding`)
- :class:`ExploreStats` -- what the explorer did (strategy, layers, passes, key layout)

The explorer knows states only as keys: an ``(n, words)`` int64 array per batch, laid
out by the generator's :class:`Encoding` (each variable's ``value - low`` in its bits,
fields packed first-fit into 62-bit words; one word for most models, as many as the
variables need otherwise). It keeps the index of the keys, the order of exploration
and the assembly of the model; it knows nothing of a model language.

The contract of a generator (:class:`StateGenerator`)
-----------------------------------------------------
Attributes: ``source`` (the file, for errors), ``kind`` (``"mdp"``/``"dtmc"``),
``encoding`` (made from its variables: names, ranges, Boolean or not),
``action_names`` (the ids choices carry index it), ``label_names``,
``state_reward_names``, ``action_reward_names`` and ``definitions`` (constants and
formulas kept with the valuations).

- ``initial_states(limit)``: the initial keys, in their order (a
  :class:`~ltlmdp.errors.StateLimitError` if more than *limit*).
- ``expand(batch, lenient=False)``: the choices of every state of a :class:`Batch`
  (its ``keys`` and its decoded ``columns``, one array per variable) as a list of
  :class:`ChoiceBlock` (per choice: batch index of its state, non-decreasing within a
  block; action id; number of entries; per entry: successor key, probability, 0 for
  none). A state's choices are listed block by block, in block order, and within a
  block in order; this order, and the order of a choice's entries, is the order in
  which the explorer numbers new states, so it must not depend on the batch. A state
  with no choice is a deadlock (the explorer's business). The generator checks its
  semantics (probabilities, ranges of the new values, expressions that fail) and
  raises its own error naming the construct and the state (``batch.describe(i)``).
  With ``lenient=True`` it raises nothing for a state that breaks the semantics:
  such states come back in :attr:`Expansion.bad`, without choices, and a state whose
  choices cannot be computed at all raises :class:`LenientFailure` with its index
  (the explorer sets it aside and asks again). The explorer asks leniently only for
  states that may be unreachable; every reachable state is expanded strictly before
  an error is reported, so the messages are the generator's strict ones.
- ``labels(batch)``, ``state_rewards(batch)``: per name, an array over the batch;
  ``action_rewards(batch, state, action)``: per name, the reward of each choice given
  by its state (batch index) and action id. Errors as for ``expand``.
- ``error(message)``: the language's exception for a problem the explorer finds (a
  deadlock refused, a reward that is not finite), naming the file.

A generator must be deterministic: a state's choices (and their order) may not depend
on the other states of its batch, on the batch's size or on what was asked before. A
padded block (every choice ``w`` entries) is made with :meth:`ChoiceBlock.padded`,
which keeps the ``(n, w, words)`` shape the explorer sorts fastest. The states where
``explore(terminal=...)`` (a predicate over a batch, compiled by the caller from its
language) holds are not handed to ``expand``.

Who checks what: the generator the semantics of its language at each state; the
explorer deadlocks, the state limit, the sums of the assembled rows (an internal
check), and that rewards are finite. Errors are reported as a state-by-state
explorer meets them (see :mod:`ltlmdp.explore.explorer`), whichever strategy runs.
"""

from ltlmdp.explore.encoding import WORD_BITS, Encoding, Variable
from ltlmdp.explore.explorer import (CHUNK, DEFAULT_STATE_LIMIT, TERMINAL_ACTION, Deadlocks,
                                     ExploreStats, Strategy, explore)
from ltlmdp.explore.interface import Batch, ChoiceBlock, Expansion, LenientFailure, StateGenerator

__all__ = ["explore", "ExploreStats", "StateGenerator", "Batch", "ChoiceBlock", "Expansion",
           "LenientFailure", "Encoding", "Variable", "WORD_BITS", "CHUNK", "DEFAULT_STATE_LIMIT",
           "TERMINAL_ACTION", "Deadlocks", "Strategy"]
