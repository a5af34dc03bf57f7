"""The whole system: master algorithm, system description, experiments, results, CLI.

The only package that knows all the others (see DESIGN.md): data flows from
``trajectory`` (reference tables) and ``components``/``fmus`` (the blocks) into the
master here, and out as pandas DataFrames.
"""
