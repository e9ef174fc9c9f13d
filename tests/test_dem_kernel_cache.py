"""Stale numba caches of the engine are removed when any kernel source changes."""

from demcal.dem import _kernel_cache as kc


def test_stale_kernel_cache_is_removed(tmp_path, monkeypatch):
    monkeypatch.setattr(kc, "_HERE", tmp_path)
    for name in kc._SOURCES:
        (tmp_path / name).write_text(f"# {name}\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    kernel = cache / "forces.gather-110.py311.nbi"
    other = cache / "simulation.cpython-311.pyc"
    kernel.write_text("x")
    other.write_text("x")
    assert kc.invalidate_stale_cache() is True          # no stamp yet: rebuild
    assert not kernel.exists() and other.exists()
    kernel.write_text("x")
    assert kc.invalidate_stale_cache() is False         # same sources: cache kept
    assert kernel.exists()
    (tmp_path / "contact.py").write_text("# changed contact law\n")
    assert kc.invalidate_stale_cache() is True          # a dependency changed
    assert not kernel.exists()
