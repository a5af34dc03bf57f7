"""Files the user asked for are complete or absent: the names of the bottom layer's
:mod:`components.common.atomic` (write-then-rename, ``*.partial.*`` names, the output
checks), where the one mechanism lives, kept here for the orchestration's callers."""

from __future__ import annotations

from components.common.atomic import (
    OutputError,
    Paths,
    atomic_output,
    atomic_outputs,
    check_outputs,
    check_writable,
    partial_path,
)

__all__ = ["OutputError", "Paths", "atomic_output", "atomic_outputs", "check_outputs",
           "check_writable", "partial_path"]
