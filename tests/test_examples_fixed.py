"""The suite's derandomized Hypothesis tests draw the same examples whatever other tests
imported before them, so a test that fails alone fails in the full suite too (conftest)."""

import importlib
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st


def drawn_examples():
    seen = []

    @given(speed=st.floats(0.05, 2.0), seed=st.integers(0, 10_000))
    def record(speed, seed):
        seen.append((speed, seed))

    record()
    return seen


def test_examples_do_not_depend_on_the_modules_imported_before(tmp_path, monkeypatch):
    if not settings.default.derandomize:
        pytest.skip("the profile draws fresh examples every run")
    before = drawn_examples()
    # a local module full of constants in the drawn ranges, as gridcov's own modules are
    # (test_benchmarks imports benchmarks/, test_anyangle_use more of gridcov)
    name = f"many_constants_{tmp_path.name}"
    floats = ", ".join(repr(0.05 + 0.0137 * k) for k in range(100))
    ints = ", ".join(str(97 * k) for k in range(100))
    (tmp_path / f"{name}.py").write_text(f"FLOATS = ({floats})\nINTS = ({ints})\n")
    monkeypatch.syspath_prepend(tmp_path)
    importlib.import_module(name)
    try:
        after = drawn_examples()
    finally:
        del sys.modules[name]
    assert after == before
