"""File digests and seeds derived from hashes."""
from __future__ import annotations

import hashlib
from pathlib import Path


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def stable_seed(*parts: object) -> int:
    """A 63-bit seed from any tuple of parts (object id, init index, purpose...).

    Hashing the parts, rather than adding small integers, means seeds never collide across
    objects and initialisations.
    """
    digest = hashlib.sha256("\x1f".join(map(str, parts)).encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1
