"""A cached kernel recompiles when a module it inlines changes (fluid/numba_cache.py)."""
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

HELPER = """
from numba import njit

@njit(inline="always", cache=True)
def term(x):
    return {value} * x
"""
KERNEL = """
from numba import njit
from .helper import term

@njit(cache=True)
def loop(x):
    return term(x)
"""


def _package(root: Path, name: str, stamped: bool, value: float) -> None:
    pkg = root / name
    pkg.mkdir(exist_ok=True)
    init = ("import os\nfrom fluid.numba_cache import stamp_package\n"
            "stamp_package(os.path.dirname(__file__))\n") if stamped else ""
    (pkg / "__init__.py").write_text(init)
    (pkg / "helper.py").write_text(textwrap.dedent(HELPER.format(value=value)))
    (pkg / "kernel.py").write_text(textwrap.dedent(KERNEL))


def _run(root: Path, name: str) -> float:
    code = f"from {name}.kernel import loop; print(loop(1.0))"
    r = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120,
                       env={"PYTHONPATH": f"{root}:{ROOT}", "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr
    return float(r.stdout.strip().splitlines()[-1])


def test_an_edit_of_an_inlined_helper_recompiles_the_kernel(tmp_path):
    """numba keys a cached kernel on its own file only: after an edit of the helper it inlines,
    a second process ran the old machine code (the unstamped control below prints 1.0 after
    the helper changed to 2; a review helper saw a mutated forces.py viscosity go unseen by
    the solver's symmetric loops). A package registered with stamp_package recompiles."""
    for name, stamped in (("stamped_pkg", True), ("plain_pkg", False)):
        _package(tmp_path, name, stamped, 1.0)
        assert _run(tmp_path, name) == 1.0
        _package(tmp_path, name, stamped, 2.0)   # the helper's file only
    assert _run(tmp_path, "stamped_pkg") == 2.0
    print("unstamped control after the edit:", _run(tmp_path, "plain_pkg"))


def test_the_solver_packages_are_stamped():
    from fluid import symmetric
    import coupling.contact as contact
    from fluid.numba_cache import LOCATORS
    assert type(symmetric._continuity_rows._cache._impl._locator) in LOCATORS
    loc = contact.penalty_2d._cache._impl._locator
    assert type(loc) in LOCATORS and {p.name for p in loc._package_folders} == {"coupling", "fluid"}


def test_a_read_only_tree_keeps_the_stamp(tmp_path):
    """Where the package's __pycache__ cannot be written (an installed, read-only tree; here a
    file in its place, which stops root too) numba caches in the user-wide folder: its own
    locator there keys on the defining file only, and after the helper changed from 1 to 2
    the kernel still gave 1 (review helper: the same as a tree made read-only for a non-root
    user). The stamped user-wide locator recompiles."""
    root = tmp_path / "tree"
    root.mkdir()
    _package(root, "ro_pkg", True, 1.0)
    for d in (root / "ro_pkg" / "__pycache__",):
        d.write_text("not a folder")   # numba's in-tree cache (and Python's bytecode) cannot go here
    cache = tmp_path / "cache"
    code = "from ro_pkg.kernel import loop; print(loop(1.0), type(loop._cache._impl._locator).__name__)"
    env = {"PYTHONPATH": f"{root}:{ROOT}", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path),
           "XDG_CACHE_HOME": str(cache)}

    def run():
        r = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120,
                           env=env)
        assert r.returncode == 0, r.stderr
        value, locator = r.stdout.strip().splitlines()[-1].split()
        return float(value), locator

    assert run()[0] == 1.0
    assert any(cache.rglob("*.nbi"))   # it did cache, in the user-wide folder
    _package(root, "ro_pkg", True, 2.0)   # the helper's file only
    value, locator = run()
    assert locator.startswith("Package"), locator
    assert value == 2.0
