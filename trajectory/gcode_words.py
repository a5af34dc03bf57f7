"""One line of a G-code program as its words (:func:`tokenize`): comments removed, letters
and numbers as RS274/NGC writes them. The reader of the program's meaning, the modal state
machine, is :mod:`trajectory.gcode`."""

from __future__ import annotations

import re

#: One word: a letter and a number; the number's pattern is unambiguous (one way to match
#: a digit string), so a line that fails cannot make the match backtrack exponentially.
_NUMBER = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)"
_WORD = re.compile(rf"([A-Z])({_NUMBER})")
_WORDS = re.compile(rf"(?:[A-Z]{_NUMBER})*")
#: A number in exponent notation (``F1e9``), which RS274/NGC does not have.
_EXPONENT = re.compile(rf"[A-Z]{_NUMBER}E[+-]?\d+")


def tokenize(text: str) -> list[tuple[str, str]]:
    """The words ``[("G", "1"), ("X", "10.5")]`` of one program line, comments removed.

    Spaces are ignored outside comments (RS274/NGC), letters may be lower case.

    Raises
    ------
    ValueError
        With what is wrong; the caller adds the file, line and text.
    """
    out, depth = [], 0
    for ch in text:
        if ch == ";" and not depth:
            break  # the rest of the line is a comment
        if ch == "(":
            if depth:
                raise ValueError("a comment inside a comment")
            depth = 1
        elif ch == ")":
            if not depth:
                raise ValueError("')' without '('")
            depth = 0
        elif not depth:
            out.append(ch)
    if depth:
        raise ValueError("a comment '(' not closed on its line")
    code = "".join(out).upper().replace(" ", "").replace("\t", "")
    if not _WORDS.fullmatch(code):
        bad = _WORDS.match(code).end()
        raise ValueError(f"cannot read {code[bad:]!r} (expected letter-number words)")
    exponent = _EXPONENT.search("".join(out).upper())
    if exponent:  # else read as a word E: 1e9 is no G-code number
        raise ValueError(f"{exponent.group(0)!r} is a number in exponent notation: G-code "
                         f"numbers are plain decimals")
    return _WORD.findall(code)


__all__ = ["tokenize"]
