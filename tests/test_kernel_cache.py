"""Cached numba kernels are dropped when a module they inline changes."""

from simcore.kernel_cache import drop_stale


def test_drop_stale_only_when_a_dependency_changed(tmp_path):
    module, dep = tmp_path / "kern.py", tmp_path / "dep.py"
    module.write_text("x = 1\n")
    dep.write_text("def f(): return 1\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()

    def cached():
        for name in ("kern.f-1.py311.nbi", "kern.f-1.py311.1.nbc"):
            (cache / name).write_bytes(b"")

    cached()
    drop_stale(str(module), str(dep))  # first sight of the dependency: cannot vouch for the cache
    assert not list(cache.glob("kern.*.nb?"))
    cached()
    (cache / "other.g-1.py311.nbi").write_bytes(b"")
    drop_stale(str(module), str(dep))  # unchanged: kept
    assert len(list(cache.glob("kern.*.nb?"))) == 2
    dep.write_text("def f(): return 2\n")
    drop_stale(str(module), str(dep))  # changed: dropped, other modules' caches untouched
    assert not list(cache.glob("kern.*.nb?"))
    assert (cache / "other.g-1.py311.nbi").exists()


def test_importing_the_tracer_leaves_the_kernel_cache_alone():
    """The tracer checks its cache before its first trace, not as a side effect of the import."""
    import subprocess
    import sys

    code = """
import numpy as np
import simcore.kernel_cache as kc
calls = []
kc.drop_stale = lambda module, *deps: calls.append(module)
import simcore.tracer as tracer
assert not [m for m in calls if m == tracer.__file__], calls
tracer.check_kernel_cache()
tracer.check_kernel_cache()
assert [m for m in calls if m == tracer.__file__] == [tracer.__file__], calls
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
