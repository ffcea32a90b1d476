"""The algorithms, in two families each written once, then one folder per algorithm.

- :mod:`acvsdps.algos.offpolicy`: off-policy actor-critic (the step loop, replay, exploration noise,
  accounting, records, evaluations, divergence checks, checkpoints); DDPG (:mod:`acvsdps.algos.ddpg`).
- :mod:`acvsdps.algos.search`: ask-evaluate-tell direct policy search (the generation loop, batched
  rollouts, counting, the mean's evaluation, checkpoints) over a small strategy protocol; CMA-ES
  (:mod:`acvsdps.algos.cmaes`).

An algorithm's folder holds everything about it: its registry entry (``__init__.py``, light: no torch),
its settings and their ranges, its memory estimate and job cost, and its backend.  ``docs/design.md``:
*Adding an off-policy algorithm*, *Adding a search strategy*.
"""

#: The built-in algorithms' entry modules, imported by the registry on first use (help texts list them in this order).
BUILTIN = ("acvsdps.algos.ddpg", "acvsdps.algos.cmaes")
