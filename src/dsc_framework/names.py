"""Names that become file names: one pattern for every name dsc-sim turns
into a file in an output folder.

A controller's name in a run (``[controllers] run``, ``--controller``, a
``[controllers.NAME]`` table, an entry point's name) becomes ``NAME.npz`` and
``NAME.csv`` in ``--out``; a sweep's name becomes its default folder
``results/NAME``. Such a name must match :data:`NAME_PATTERN` (our choice:
letters, digits and ``_ . + -``, not starting with a dot, at most
:data:`NAME_MAX` characters), so that it names one file inside the folder:
no path separator, no ``..``, no NUL or control character, no hidden file.
"""

from __future__ import annotations

import re

from .errors import InputError

__all__ = ["NAME_MAX", "NAME_PATTERN", "check_name", "is_valid_name", "shown"]

#: The names dsc-sim writes as files (our choice; see the module docstring).
NAME_PATTERN = r"[A-Za-z0-9_][A-Za-z0-9_.+-]*"
#: Longest name [characters] (our choice: well under the file systems' 255 bytes, with room for a suffix).
NAME_MAX = 100
_NAME_RE = re.compile(NAME_PATTERN)
#: Longest echo of a user's value in a message [characters] (our choice).
SHOWN_MAX = 80


def shown(value: object, limit: int = SHOWN_MAX) -> str:
    """``repr(value)``, cut to ``limit`` characters (a message stays one line)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 5] + "...'" + f" ({len(text)} chars)"


def is_valid_name(name: object) -> bool:
    """Whether ``name`` is a string matching :data:`NAME_PATTERN` of at most :data:`NAME_MAX` characters."""
    return isinstance(name, str) and len(name) <= NAME_MAX and _NAME_RE.fullmatch(name) is not None


def check_name(name: object, what: str, where: str) -> str:
    """``name`` if it is valid (:func:`is_valid_name`), else :class:`InputError`
    naming it, ``what`` it is (e.g. "controller name"), ``where`` it came from
    (e.g. "--controller") and the pattern."""
    if is_valid_name(name):
        assert isinstance(name, str)
        return name
    why = ""
    if isinstance(name, str):
        if "/" in name or "\\" in name:
            why = " (a path separator)"
        elif name.startswith("."):
            why = " (a leading dot)"
        elif any(ord(c) < 32 or ord(c) == 127 for c in name):
            why = " (a control character)"
        elif len(name) > NAME_MAX:
            why = f" (longer than {NAME_MAX} characters)"
    valid = f"a name matching {NAME_PATTERN} of at most {NAME_MAX} characters"
    raise InputError(
        f"{what} {shown(name)} from {where} is not a valid file name{why}: it must match {NAME_PATTERN} "
        f"(letters, digits, _ . + -; not starting with a dot)",
        key=where,
        value=name,
        valid=valid,
    )
