"""The module paths of before the redesign still resolve every name, with a DeprecationWarning."""

import importlib

import pytest

import ehsa_jax as ej

OLD = [
    ("ehsa_jax.gradients", "sensitivity", ej.sensitivity),
    ("ehsa_jax.gradients", "one_at_a_time", ej.one_at_a_time),
    ("ehsa_jax.gradients", "calibrate", ej.calibrate),
    ("ehsa_jax.gradients", "REPORT_SWEEPS", ej.report.REPORT_SWEEPS),
    ("ehsa_jax.gradients", "REPORT_QUOTES", ej.report.REPORT_QUOTES),
    ("ehsa_jax.design", "optimise_ehsa", ej.optimise_ehsa),
    ("ehsa_jax.measured", "read_log", ej.analysis.read_log),
    ("ehsa_jax.measured", "analyse", ej.analysis.analyse),
]


@pytest.mark.parametrize("module, name, new", OLD, ids=[f"{m}.{n}" for m, n, _ in OLD])
def test_old_module_paths_resolve_with_a_warning(module, name, new):
    with pytest.warns(DeprecationWarning, match=name):
        assert getattr(importlib.import_module(module), name) is new


def test_old_module_paths_reject_unknown_names():
    with pytest.raises(AttributeError):
        importlib.import_module("ehsa_jax.measured").no_such_name
