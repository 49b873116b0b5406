"""Test configuration: a fixed, derandomised hypothesis profile so CI runs are reproducible.

``GFONET_LONG=1`` selects the ``long`` profile (more examples) for sweeps outside CI; tests that set
their own example count take it from ``support.examples``.
"""

import importlib
import pkgutil

import pytest
from hypothesis import HealthCheck, settings
from support import LONG

# Hypothesis mixes in constants from the project's modules loaded so far, so the examples a test
# draws would depend on which tests ran before it in the same process (and xdist's split). Loading
# every module of the product first makes each test draw the same examples in every run.
for _package in ("circuit", "fixedpoint", "gfonet"):
    for _module in pkgutil.walk_packages(importlib.import_module(_package).__path__, f"{_package}."):
        importlib.import_module(_module.name)

settings.register_profile(
    "ci",
    derandomize=True,
    database=None,  # no examples replayed from earlier local runs: every run draws the same ones
    max_examples=25,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.register_profile("long", max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("long" if LONG else "ci")


@pytest.fixture
def no_solver(monkeypatch):
    """reference_solve refused: what runs after this calls no solver at setup."""
    import circuit.reference

    def refuse(*args, **kwargs):
        raise AssertionError("the setup called a solver")

    monkeypatch.setattr(circuit.reference, "reference_solve", refuse)
