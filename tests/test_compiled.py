"""Compiled CasADi functions: the same values as CasADi's virtual machine, and a silent
fallback to it when no compiler or cache is usable."""

import casadi as ca
import numpy as np
import pytest

from probskin.estimation import compiled as cmod


def _function(name):
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    return ca.Function(name, [x, p], [ca.sin(x) * p[0] + ca.exp(p[1]) * ca.sumsqr(x), ca.jacobian(ca.sin(x) * p[0], x)])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv(cmod.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(cmod.DISABLE_ENV, raising=False)
    cmod.compiled.cache_clear()
    yield tmp_path / "cache"
    cmod.compiled.cache_clear()


@pytest.mark.skipif(cmod._compiler() is None, reason="no C compiler on this machine")
def test_compiled_function_gives_identical_values_and_is_cached(cache):
    F = _function("probe_a")
    G = cmod.compiled(F)
    assert G is not F and len(list(cache.glob("probe_a-*.so"))) == 1
    rng = np.random.default_rng(0)
    for _ in range(5):
        x, p = rng.normal(size=3), rng.normal(size=2)
        for a, b in zip(F(x, p), G(x, p)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    cmod.compiled.cache_clear()
    assert cmod.compiled(F) is not F and len(list(cache.glob("*.so"))) == 1  # reused, not rebuilt


def test_without_compiler_or_when_disabled_the_function_itself_is_used(cache, monkeypatch):
    F = _function("probe_b")
    monkeypatch.setenv(cmod.DISABLE_ENV, "1")
    assert cmod.compiled(F) is F
    monkeypatch.delenv(cmod.DISABLE_ENV)
    cmod.compiled.cache_clear()
    monkeypatch.setenv("CC", str(cache.parent / "no-such-compiler"))
    assert cmod.compiled(F) is F
    assert not list(cache.glob("*.so"))
