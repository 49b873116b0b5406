"""The discrete map of the networks set up from the data and the envelope alone
(circuit.preconditioning.design): every load of the envelope and random starts converge to the
reference optimum, and neither gfonet.solve's 'discrete' method nor the C core's setup calls a
solver.

Oracle: the reference solver (Clarabel) for each load's optimum, called by the test only.
"""

import numpy as np
import pytest
from support import random_start

import gfonet
from circuit.discrete import run_discrete
from circuit.errors import InputError
from circuit.grasps import real_grasp
from circuit.network import split_state
from circuit.preconditioning import design
from circuit.problem import Contact, GraspProblem, ProblemError
from circuit.reference import reference_solve
from circuit.simulate import settle
from fixedpoint.core import FixedPointSolver

FORCE_TOL = 1e-6  # relative force error once the map settled to residual 1e-10


def _pyramid_grasp(seed=21, contacts=4):
    rng = np.random.default_rng(seed)
    while True:
        problem = real_grasp(rng, contacts, "pyramid:20", "box")
        try:
            made = design(problem)
        except ProblemError:
            continue
        if reference_solve(problem).success:
            return problem, made


def _envelope_loads(problem, rng, count):
    env = problem.design_envelope
    for _ in range(count):
        f, t = rng.normal(size=3), rng.normal(size=3)
        size = rng.uniform(0.2, 1.0)
        yield size * np.concatenate([f / np.linalg.norm(f) * env.max_force, t / np.linalg.norm(t) * env.max_torque])


@pytest.mark.parametrize("network", ["improved", "paper"])
def test_every_sampled_envelope_load_converges_from_the_cold_start(network):
    problem, _ = _pyramid_grasp()
    made = design(problem, network)
    rng = np.random.default_rng(4)
    checked = 0
    for wrench in _envelope_loads(problem, rng, 3):
        ref = reference_solve(problem.with_wrench(wrench))
        if not ref.success:  # a load the grasp cannot hold at all is no test of the design
            continue
        result = run_discrete(made.equivalent(wrench), made.scheme(), max_steps=60_000, tol=1e-9)
        assert result.success, result.message
        x = made.preconditioner.forces(split_state(made.problem, result.u)[0])
        assert np.linalg.norm(x - ref.x) <= FORCE_TOL * np.linalg.norm(ref.x) * 10
        checked += 1
    assert checked >= 2


def test_random_starts_converge_to_the_optimum():
    problem, made = _pyramid_grasp(seed=8)
    ref = reference_solve(problem)
    rng = np.random.default_rng(9)
    eq = made.problem
    for _ in range(3):
        u0 = random_start(made, rng)
        result = run_discrete(eq, made.scheme(), max_steps=80_000, u0=u0, tol=1e-9)
        assert result.success, result.message
        x = made.preconditioner.forces(split_state(eq, result.u)[0])
        assert np.linalg.norm(x - ref.x) <= 10 * FORCE_TOL * np.linalg.norm(ref.x)


# the envelope setup's loose force bound costs the core resolution: measured 4e-6 to 9e-5 on seeded
# grasps (docs/float_model.md, "In fixed point, measured"), short of the tuned setup's 1e-6
CORE_FORCE_TOL = 1e-3


@pytest.mark.parametrize("method, tol", [("discrete", 10 * FORCE_TOL), ("fixed", CORE_FORCE_TOL)])
def test_solve_with_a_network_calls_no_solver(method, tol, request):
    problem, _ = _pyramid_grasp()
    ref = reference_solve(problem)
    request.getfixturevalue("no_solver")
    result = gfonet.solve(problem, method=method, network="improved")
    assert result.status == "solved", result.message
    assert np.linalg.norm(result.forces.ravel() - ref.x) <= tol * np.linalg.norm(ref.x)
    assert result.diagnostics["network"] == "improved"


def test_solve_network_with_the_improved_network_settles_where_the_paper_network_does_not(request):
    # the same continuous-time circuit (4) with the improved network's weights: measured on the
    # grasps of seeds 1-8, the paper's weights settle 1 of 8 in 20,000 time constants, the improved
    # ones 7 of 8 (seed 5 stays at residual 1.5e-3); this is seed 1
    problem, _ = _pyramid_grasp(seed=1)
    ref = reference_solve(problem)
    assert not settle(problem).success  # equation (4) with the paper's weights, as given
    request.getfixturevalue("no_solver")
    # the pyramid's default is the dual network (tests/test_dual_network.py)
    for network, ran in (("improved", "improved"), (None, "dual")):
        result = gfonet.solve(problem, method="network", network=network)
        assert result.status == "solved", result.message
        assert np.linalg.norm(result.forces.ravel() - ref.x) <= 10 * FORCE_TOL * np.linalg.norm(ref.x)
        assert result.diagnostics["network"] == ran


@pytest.mark.parametrize("method", ["network", "discrete"])
def test_solve_runs_the_paper_network_where_the_envelope_setup_is_refused(method):
    # a load no internal force can squeeze past: the improved setup is refused, the paper's runs
    # (for 'discrete' with the step rule tuned at the reference optimum)
    contacts = (Contact.make([0, 1, 0], [0, -1, 0], 0.6), Contact.make([0, -1, 0], [0, 1, 0], 0.6))
    problem = GraspProblem(contacts, [0, 0, 0.1, 0, 0, 0], "pyramid:4")
    with pytest.raises(ProblemError):
        design(problem)
    result = gfonet.solve(problem, method=method)
    assert result.diagnostics["network"] == {"network": "paper", "discrete": "tuned"}[method]
    assert "setup was refused" in result.message
    assert result.diagnostics["network_refused"].startswith(("contacts:", "envelope:"))
    with pytest.raises(ProblemError, match="momentum"):
        gfonet.solve(problem, method="discrete", momentum=True)


@pytest.mark.parametrize("method, network, tol", [("discrete", "dual", 1e-5), ("fixed", "dual", CORE_FORCE_TOL)])
def test_solve_runs_its_default_network_with_momentum_on_the_pyramid(method, network, tol, request):
    problem, _ = _pyramid_grasp()
    ref = reference_solve(problem)
    request.getfixturevalue("no_solver")
    result = gfonet.solve(problem, method=method)
    assert result.status == "solved", result.message
    assert result.diagnostics["network"] == network and result.diagnostics["momentum"] is True
    plain = gfonet.solve(problem, method=method, momentum=False)
    assert plain.status == "solved" and plain.diagnostics["momentum"] is False
    assert result.diagnostics["steps"] < plain.diagnostics["steps"]
    for answer in (result, plain):
        assert np.linalg.norm(answer.forces.ravel() - ref.x) <= tol * np.linalg.norm(ref.x)


def test_solve_refuses_momentum_where_it_does_not_run():
    problem, _ = _pyramid_grasp()
    with pytest.raises(ProblemError, match="friction"):  # the core's momentum: the pyramid only
        gfonet.solve(problem.with_friction("paraboloid"), method="fixed", network="improved", momentum=True)
    with pytest.raises(InputError, match="momentum"):
        gfonet.solve(problem, method="reference", momentum=True)


def test_solve_refuses_a_network_for_other_methods():
    problem, _ = _pyramid_grasp()
    with pytest.raises(InputError, match="network"):
        gfonet.solve(problem, method="reference", network="improved")
    with pytest.raises(InputError, match="network.*'tuned'"):
        gfonet.solve(problem, method="network", network="tuned")
    with pytest.raises(InputError, match="network"):
        gfonet.solve(problem, method="fixed", network="best")
    with pytest.raises(InputError, match="momentum"):
        gfonet.solve(problem, method="fixed", network="tuned", momentum=True)


def test_solve_tuned_runs_the_paper_network_stepped_at_the_optimum():
    problem, _ = _pyramid_grasp()
    ref = reference_solve(problem)
    for method in ("discrete", "fixed"):
        result = gfonet.solve(problem, method=method, network="tuned")
        assert result.status == "solved" and result.diagnostics["network"] == "tuned", result.message
        assert np.linalg.norm(result.forces.ravel() - ref.x) <= 1e-5 * np.linalg.norm(ref.x)


def test_core_setup_from_the_envelope_calls_no_solver_and_does_not_saturate(request):
    problem, _ = _pyramid_grasp()
    ref = reference_solve(problem)
    request.getfixturevalue("no_solver")
    solver = FixedPointSolver(problem, network="improved")
    result = solver.solve(20_000)
    assert result.status == "converged" and result.saturations == 0
    assert np.linalg.norm(result.forces.ravel() - ref.x) <= CORE_FORCE_TOL * np.linalg.norm(ref.x)


def test_core_set_up_from_the_envelope_reports_a_load_outside_it_and_recovers():
    problem, _ = _pyramid_grasp()
    env = problem.design_envelope
    solver = FixedPointSolver(problem, network="improved")
    assert solver.solve(20_000).status == "converged"
    # the envelope's test (force part of L^-1 f_ext) cannot flag a load inside it: its border
    border = problem.wrench.copy()
    border[:3] *= 0.999 * env.max_force / np.linalg.norm(problem.wrench[:3])
    border[3:] *= 0.999 * env.max_torque / np.linalg.norm(problem.wrench[3:])
    solver.set_wrench(border)
    assert solver.run(20_000).status != "outside_envelope"
    solver.set_wrench(3 * border)
    assert solver.run(20_000).status == "outside_envelope"
    solver.set_wrench(problem.wrench)  # back inside: converges again, no reset
    result = solver.run(20_000)
    assert result.status == "converged" and result.saturations == 0
    ref = reference_solve(problem)
    assert np.linalg.norm(result.forces.ravel() - ref.x) <= CORE_FORCE_TOL * np.linalg.norm(ref.x)
