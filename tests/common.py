"""Shared test helpers: one tolerance table and one ``assert_close``.

Tolerances, and why:

* ``EXACT`` (float64, 1e-10): two computations of the same closed form (autograd vs the paper's
  hand-derived update) that differ only by floating-point rounding.
* ``GRADCHECK`` (float64, eps 1e-6, atol 1e-5): finite differences, whose truncation error is O(eps²).
* ``FLOAT32`` (1e-5): float32 results compared with a float32 recomputation of the same thing.
* ``STEADY`` (float64, 1e-9): a linear system run to its steady state, against the steady state's closed form; after
  the run (about 50 time constants) the transient left is below 1e-12 (4e-15 measured), so 1e-9 is rounding's margin.
* ``FAST_PATH`` (float64, 1e-9): the same quantity computed by a different sequence of operations (a closed-form
  jvp against ``torch.func.jvp``, a whole task update by the fast path against the general one); rounding compounds
  over a few hundred ops and a few substeps, so 1e-9, not 1e-10.
* ``FINITE_DIFFERENCE`` (float64, 1e-6): central differences at step 1e-5, whose truncation error is O(h²) ≈ 1e-10
  times the third derivative (up to ~1e3 for the links' lengths in the tasks' units).
* ``CONVERGED`` (float64, atol 1e-9): an iteration that converges quadratically (Gauss–Newton inverse kinematics)
  run far past convergence, or an exact integer/closed-form answer recomputed from float64 data (~1e-15 measured).
"""

from __future__ import annotations

import torch

EXACT = {"rtol": 1e-10, "atol": 1e-10}
GRADCHECK = {"eps": 1e-6, "atol": 1e-5, "rtol": 1e-4}
FLOAT32 = {"rtol": 1e-5, "atol": 1e-5}
STEADY = {"rtol": 1e-9, "atol": 1e-9}
FAST_PATH = {"rtol": 1e-9, "atol": 1e-9}
FINITE_DIFFERENCE = {"rtol": 1e-6, "atol": 1e-6}
CONVERGED = {"rtol": 0.0, "atol": 1e-9}


def assert_close(actual, expected, tol=EXACT, msg: str = "") -> None:
    """``torch.testing.assert_close`` with the named tolerance."""
    torch.testing.assert_close(actual, expected, rtol=tol["rtol"], atol=tol["atol"], msg=msg or None)


def run_task(task: str, **overrides):
    """Build a registered task with ``overrides``, roll it out for its ``steps`` with a Recorder: ``(job, data)``."""
    from pcaif.runner import record_task

    return record_task(task, overrides)
