"""numba's on-disk cache keyed on every source file a package's kernels compile in.

numba decides whether a cached kernel is current from the file that defines it alone. A kernel
that inlines or calls njit functions of another module (symmetric.py's pair loops inline
forces.py's viscosity and kernel gradients; coupling/contact.py calls fluid.kernels) keeps its
old machine code when only that other module changes: after an edit of forces.py the solver
ran the loops compiled before it (a review helper's mutated viscosity went unseen by every
solver test), and so would an installation updated in place. Here a package's kernels carry,
besides numba's own stamp, the digest of every ``*.py`` file of the packages they depend on,
so an edit anywhere there recompiles them.

``stamp_package(path, also=())`` registers a package folder (and the folders it depends on);
the locators below take over numba's user-provided (NUMBA_CACHE_DIR), in-tree and user-wide
(a read-only source tree) locators for functions defined there and leave every other function
to numba.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

from numba.core import caching

_PACKAGES: dict[Path, tuple[Path, ...]] = {}   # package folder -> folders its kernels depend on


_MEMO: dict[tuple, str] = {}


def _digest(folders: tuple[Path, ...]) -> str:
    """sha256 over the names and bytes of every *.py file in ``folders`` (not recursive),
    kept while none of the files' (name, mtime, size) changes."""
    files = [f for folder in folders for f in sorted(folder.glob("*.py"))]
    key = tuple((str(f), st.st_mtime_ns, st.st_size) for f in files for st in (f.stat(),))
    if key not in _MEMO:
        h = hashlib.sha256()
        for f in files:
            h.update(f"{f.parent.name}/{f.name}\0".encode())
            h.update(f.read_bytes())
        _MEMO[key] = h.hexdigest()
    return _MEMO[key]


def _folders_of(py_file: str) -> tuple[Path, ...] | None:
    return _PACKAGES.get(Path(os.path.abspath(py_file)).parent)


class _PackageStamp:
    """Mixin: numba's source stamp plus the digest of the package's dependency folders."""

    def get_source_stamp(self):
        return (super().get_source_stamp(), _digest(self._package_folders))

    @classmethod
    def from_function(cls, py_func, py_file):
        folders = _folders_of(py_file)
        if folders is None:
            return None
        self = super().from_function(py_func, py_file)
        if self is not None:
            self._package_folders = folders
        return self


def _numba_class(*names):
    for n in names:  # (numba 0.59 named them with a leading underscore)
        if hasattr(caching, n):
            return getattr(caching, n)
    return None


_IN_TREE = _numba_class("InTreeCacheLocator", "_InTreeCacheLocator")
_USER = _numba_class("UserProvidedCacheLocator", "_UserProvidedCacheLocator")
_USER_WIDE = _numba_class("UserWideCacheLocator", "_UserWideCacheLocator")
_IMPL = _numba_class("CacheImpl", "_CacheImpl")
# numba's order: the NUMBA_CACHE_DIR folder, the package's __pycache__, and where that is not
# writable (an installed, read-only tree) the user-wide cache folder; without a stamped
# user-wide locator numba's own took over there, keyed on the defining file alone (a kernel
# kept its old inlined helper after an update in place: 1.0 after the helper changed to 2)
_BASES = (_USER, _IN_TREE, _USER_WIDE)
LOCATORS = tuple(type(f"Package{base.__name__.lstrip('_')}", (_PackageStamp, base), {"__module__": __name__})
                 for base in _BASES if base is not None)


def stamp_package(path: str | Path, also: tuple[str | Path, ...] = ()) -> None:
    """Key the cached kernels defined in the folder ``path`` on its sources and those of
    ``also`` (call before the package's kernels are decorated, i.e. in its __init__)."""
    folder = Path(os.path.abspath(path))
    _PACKAGES[folder] = (folder,) + tuple(Path(os.path.abspath(p)) for p in also)
    classes = getattr(_IMPL, "_locator_classes", None)
    if classes is None or len(LOCATORS) != len(_BASES):  # another numba layout: its own per-file stamps
        return
    for loc in reversed(LOCATORS):  # ahead of numba's own: user-provided dir, in-tree, user-wide
        if loc not in classes:
            classes.insert(0, loc)
