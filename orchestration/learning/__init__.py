"""Learning control over repeated contours (issue 28, ``docs/learning.md``).

- :mod:`orchestration.learning.ilc`: the ILC updates between trials (``IterativeLearning``
  per axis, ``CrossCoupledILC`` in the path frame of Eq. 15), the zero-phase Q, the shaped
  reference table a trial plays;
- :mod:`orchestration.learning.convergence`: the loop model ``T(z)`` from the tuning's
  linearization and the monotonic-convergence rule (L1) checked with python-control;
- :mod:`orchestration.learning.trials`: the trials (each a run from the same initial state)
  and their per-trial metrics.

The repetitive controller is a block of the loop (:mod:`components.learning`).
"""
