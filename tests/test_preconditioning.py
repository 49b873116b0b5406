"""The improved network's change of variables (circuit.preconditioning): its equilibria are the
original problem's KKT points, the forces come back exactly, and the setup needs no solver.

Oracles: the reference solver (Clarabel) for the original problem's optimum, mapped by the change
of variables into the equivalent problem, whose own KKT residuals must then vanish; for the
whitening, G G' of the equivalent problem (with the x steps) must be the identity.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import examples

import circuit.reference
from circuit.grasps import real_grasp
from circuit.network import kkt_residuals, split_state
from circuit.preconditioning import Preconditioner, check_network, design, envelope_bounds
from circuit.problem import ProblemError
from circuit.reference import reference_solve
from circuit.testing import resistible_grasps

MODELS = {
    "paraboloid": st.just("paraboloid"),
    "cone": st.just("cone"),
    "pyramid": st.integers(3, 20).map(lambda k: f"pyramid:{k}"),
}
# KKT residuals of the reference optimum itself, mapped: the reference is accurate to about 1e-9
MAPPED_KKT_TOL = 1e-6


def _random_preconditioner(rng, m):
    """Any positive force units, objective unit and lower-triangular whitening factor."""
    L = np.tril(rng.normal(size=(6, 6)), -1) + np.diag(rng.uniform(0.5, 2.0, size=6))
    return Preconditioner(rng.uniform(0.2, 5.0, size=m), L, float(rng.uniform(0.1, 10.0)))


@pytest.mark.parametrize("model", sorted(MODELS))
@settings(max_examples=examples(10), deadline=None)
@given(data=st.data())
def test_equivalent_problem_has_the_mapped_optimum_as_kkt_point(model, data):
    problem = data.draw(resistible_grasps(min_contacts=2, max_contacts=5, frictions=MODELS[model]))
    ref = reference_solve(problem)
    assert ref.success
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    pre = _random_preconditioner(rng, problem.m)
    equivalent = pre.problem(problem)
    u = pre.state(problem, ref.state)
    # the original optimum's own residuals, in the equivalent problem's units
    original = kkt_residuals(problem, ref.state).worst
    mapped = kkt_residuals(equivalent, u)
    scale = max(1.0, float(np.abs(u).max()))
    assert mapped.stationarity * equivalent.force_scale <= MAPPED_KKT_TOL * scale + 10 * original * scale
    assert mapped.equilibrium * equivalent.force_scale <= MAPPED_KKT_TOL * scale
    # forces and the whole state come back exactly (to rounding)
    np.testing.assert_allclose(pre.forces(split_state(equivalent, u)[0]), ref.x, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(pre.physical_state(problem, u), ref.state, rtol=1e-9, atol=1e-12)


def _real_grasps(friction, count, seed=11):
    """Seeded real grasps whose design succeeds and whose reference solve does too."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        problem = real_grasp(rng, int(rng.choice((3, 4, 6))), friction, str(rng.choice(("sphere", "box", "cylinder"))))
        try:
            d = design(problem)
        except ProblemError:
            continue
        out.append((problem, d))
    return out


@pytest.mark.parametrize("friction", ["paraboloid", "pyramid:20", "cone"])
def test_design_whitens_g_and_keeps_the_optimum(friction):
    for problem, d in _real_grasps(friction, 3):
        hx = d.steps[0]
        np.testing.assert_allclose((d.problem.G * hx) @ d.problem.G.T, np.eye(6), atol=1e-9)
        ref = reference_solve(problem)
        if not ref.success:
            continue
        u = d.preconditioner.state(problem, ref.state)
        assert kkt_residuals(d.problem, u).equilibrium < 1e-8


def test_design_needs_no_solver(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the setup called a solver")

    monkeypatch.setattr(circuit.reference, "reference_solve", refuse)
    monkeypatch.setattr(circuit.reference, "general_solve", refuse)
    for friction in ("paraboloid", "pyramid:20", "cone"):
        assert _real_grasps(friction, 2)


def test_envelope_bounds_hold_the_optimum_of_envelope_loads():
    rng = np.random.default_rng(3)
    for problem, _ in _real_grasps("pyramid:20", 4):
        bounds = envelope_bounds(problem)
        env = problem.design_envelope
        for _ in range(3):
            f, t = rng.normal(size=3), rng.normal(size=3)
            wrench = np.concatenate([f / np.linalg.norm(f) * env.max_force, t / np.linalg.norm(t) * env.max_torque])
            ref = reference_solve(problem.with_wrench(wrench * rng.uniform(0.3, 1.0)))
            if not ref.success:
                continue
            assert np.linalg.norm(ref.x) <= bounds.force
            y = split_state(problem, ref.state)[1].reshape(problem.m, -1)
            assert np.all(y.max(axis=1) <= bounds.multiplier * (1 + 1e-9))


def test_unknown_network_is_refused_by_name():
    with pytest.raises(ProblemError, match="network"):
        check_network("fast")
