"""Recording meshcat commands in-process, and sharing the binary pieces they have in common."""

from __future__ import annotations

from collections import Counter
from typing import Any


class _RecordingWindow:
    """Stands in for meshcat's ``ViewerWindow``: keeps the packed commands
    (the bytes a meshcat server would store) instead of sending them."""

    def __init__(self) -> None:
        self.commands: list[bytes] = []
        self.payloads: list[list[bytes]] = []  # the large binary leaves of each command, in packing order

    def send(self, command: Any) -> None:
        import umsgpack

        data = command.lower()
        self.commands.append(umsgpack.packb(data))
        self.payloads.append(_large_payloads(data))


#: Binary payloads (typed arrays, file bytes) of at least this many bytes that
#: occur in several commands - the meshes of several runs of one robot, or of
#: the two arms of a composed one - are stored once in the page.
_SHARED_MIN = 1024


def _large_payloads(obj: Any) -> list[bytes]:
    import umsgpack

    if isinstance(obj, dict):
        return [p for value in obj.values() for p in _large_payloads(value)]
    if isinstance(obj, (list, tuple)):
        return [p for value in obj for p in _large_payloads(value)]
    if isinstance(obj, umsgpack.Ext):
        obj = obj.data
    return [bytes(obj)] if isinstance(obj, (bytes, bytearray)) and len(obj) >= _SHARED_MIN else []


def _share_payloads(commands: list[bytes], payloads: list[list[bytes]]) -> tuple[list[bytes], list[list[bytes | int]]]:
    """``(shared, parts)``: every payload that occurs more than once goes once
    into ``shared``, and each command becomes a list of byte strings and
    indices into ``shared`` that concatenate back to exactly its bytes."""
    count = Counter(p for found in payloads for p in found)
    index: dict[bytes, int] = {}
    out: list[list[bytes | int]] = []
    for command, found in zip(commands, payloads, strict=True):
        parts: list[bytes | int] = []
        start = 0
        for p in found:
            at = command.find(p, start) if count[p] > 1 else -1
            if at >= 0:  # the bytes there are p's, wherever p's leaf was packed
                parts += [command[start:at], index.setdefault(p, len(index))]
                start = at + len(p)
        parts.append(command[start:])
        out.append(parts)
    return list(index), out
