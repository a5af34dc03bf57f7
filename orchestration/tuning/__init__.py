"""Tuning (``contouring tune``): the loop linearized through the blocks, the constraints
of ``docs/tuning.md``, the optimizer and the gains file."""
