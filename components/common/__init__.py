"""The bottom layer: what every package needs and none may own (standard library only).

- :mod:`components.common.atomic` -- files the user asked for are whole or absent:
  write-then-rename beside the destination, the ``*.partial.*`` name of an incomplete
  output, and the refusal of outputs that would destroy an input;
- :mod:`components.common.errors` -- :class:`~components.common.errors.ContouringError`,
  the root of every library error, carrying the ``parameters`` its message names, and the
  :class:`~components.common.errors.NamesParameters` mixin (warnings use it too);
- :mod:`components.common.units` -- the SI base units of FMI 2.0 / SSP 1.0 and the
  exponents of the unit symbols the blocks use.

It sits inside :mod:`components` because ``components`` is the one package every other
imports and the one the FMUs carry (vendored with this sub-package), and it imports
nothing of the project (``tests/test_architecture.py``), so that ``components``,
``fmus``, ``trajectory`` and ``orchestration`` can all import it.
"""
