"""Recording meshcat commands in-process, and sharing the binary pieces they have in common."""

from __future__ import annotations

import re
from collections import Counter
from typing import Any

#: meshcat names every scene element by ``uuid.uuid1()`` (the host's MAC
#: address and the time); recorded commands get deterministic ids instead.
_UUID1 = re.compile(r"^[0-9a-f]{8}-[0-9a-f]{4}-1[0-9a-f]{3}-[0-9a-f]{4}-[0-9a-f]{12}$")


def _stable_ids(obj: Any, ids: dict[str, str]) -> Any:
    """``obj`` with every uuid1 string replaced by ``00000000-0000-4000-8000-<n>``,
    ``n`` counting the distinct ones in order of appearance (the same uuid, the
    same id: references between elements stay intact). Our choice, so that
    identical runs give byte-identical pages that do not reveal the machine."""
    if isinstance(obj, str):
        if _UUID1.match(obj):
            return ids.setdefault(obj, f"00000000-0000-4000-8000-{len(ids):012x}")
        return obj
    if isinstance(obj, dict):
        return {_stable_ids(k, ids): _stable_ids(v, ids) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_stable_ids(v, ids) for v in obj]
    if isinstance(obj, tuple):
        return tuple(_stable_ids(v, ids) for v in obj)
    return obj


class RecordingWindow:
    """Stands in for meshcat's ``ViewerWindow``: keeps the packed commands
    (the bytes a meshcat server would store) instead of sending them."""

    def __init__(self) -> None:
        self.commands: list[bytes] = []
        self.payloads: list[list[bytes]] = []  # the large binary leaves of each command, in packing order
        self.ids: dict[str, str] = {}  # meshcat's uuid1 ids -> deterministic ones

    def send(self, command: Any) -> None:
        import umsgpack

        data = _stable_ids(command.lower(), self.ids)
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


def share_payloads(commands: list[bytes], payloads: list[list[bytes]]) -> tuple[list[bytes], list[list[bytes | int]]]:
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
