"""Which code made a run: a digest of the solver's sources, stored in every summary.json.

``cases report`` reuses a finished run only when its digest equals the running code's, so that a
report made after a change to the solver never mixes in results of the old code. The digest
covers the Python sources of the four packages (fluid, structure, coupling, cases), their
relative paths included; it works without git and sees uncommitted edits.
"""
from __future__ import annotations

import functools
import hashlib
from pathlib import Path

PACKAGES = ("fluid", "structure", "coupling", "cases")


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 (first 16 hex digits) over the packages' ``*.py`` files, in path order."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            h.update(path.relative_to(root).as_posix().encode())
            h.update(b"\0")
            h.update(path.read_bytes())
            h.update(b"\0")
    return h.hexdigest()[:16]
