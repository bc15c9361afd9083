"""Where numba caches the compiled kernels: one folder per state of the package's sources.

numba checks a cached function against its own file only, not against the modules it calls, so
the folder is keyed by every package file's size and modification time: any edit, or an upgrade
in place, starts a fresh cache. ``NUMBA_CACHE_DIR`` set by the user is kept.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def source_key(root: Path) -> str:
    """A short digest of the relative path, size and mtime of every ``.py`` file under ``root``."""
    h = hashlib.blake2b(digest_size=8)
    for p in sorted(root.rglob("*.py")):
        st = p.stat()
        h.update(f"{p.relative_to(root).as_posix()}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()


def use_keyed_cache(root: Path) -> None:
    """Set ``NUMBA_CACHE_DIR`` to ``<user cache>/funnel_mj/numba/<source key>`` (unless set)."""
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = base / "funnel_mj" / "numba" / source_key(root)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:  # no writable cache: numba's own default (beside the sources) applies
        return
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
