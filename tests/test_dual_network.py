"""The dual network (circuit.dual_network): its projection is the nearest point of the pyramid, its
equilibria are the KKT points, the plain map climbs the dual function from every start, and the
map and the continuous-time circuit settle to the reference optimum.

Oracles: scipy's non-negative least squares for the projection's optimality conditions, the
reference solver (Clarabel) for the optimum and its multipliers, called by the tests only.
"""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.optimize import nnls

import gfonet
from circuit.dual_network import (
    advance_circuit,
    dual_network,
    project_cone,
    project_paraboloid,
    project_pyramid,
    run_dual_map,
    settle_dual,
)
from circuit.errors import InputError
from circuit.grasps import real_grasp
from circuit.problem import Contact, GraspProblem, ProblemError
from circuit.reference import ReferenceSolverError, reference_solve
from circuit.testing import resistible_grasps

PYRAMIDS = st.integers(3, 24).map(lambda k: f"pyramid:{k}")
MODELS = st.one_of(PYRAMIDS, st.sampled_from(["paraboloid", "cone"]))
FORCE_TOL = 1e-6  # relative force error once a run settled to residual 1e-10


def facet_normals(mu: float, facets: int) -> np.ndarray:
    a = 2 * np.pi * np.arange(facets) / facets
    return np.stack([np.cos(a), np.sin(a), np.full(facets, -mu * np.cos(np.pi / facets))], axis=1)


def solvable_grasp(rng, m: int, friction: str, shape: str) -> GraspProblem:
    """The first grasp of real_grasp's draws that the reference solves."""
    for _ in range(50):
        problem = real_grasp(rng, m, friction, shape)
        try:
            if reference_solve(problem).success:
                return problem
        except ReferenceSolverError:
            continue
    raise AssertionError("no solvable grasp in 50 draws")


def relative(x, x_star) -> float:
    return float(np.linalg.norm(x - x_star) / np.linalg.norm(x_star))


@settings(max_examples=200)
@given(
    v=arrays(float, 3, elements=st.floats(-1e3, 1e3)),
    mu=st.floats(0.05, 3.0),
    facets=st.integers(3, 32),
)
def test_the_projection_is_the_nearest_point_of_the_pyramid(v, mu, facets):
    """x = P(v) is feasible and v - x lies in the normal cone at x: a non-negative combination of
    the facets active at x, orthogonal to x (the optimality conditions of the nearest point)."""
    x = project_pyramid(v[None], np.array([mu]), facets)[0]
    N = facet_normals(mu, facets)
    size = max(1.0, float(np.abs(v).max()))
    assert np.all(N @ x <= 1e-12 * size)
    active = np.abs(N @ x) <= 1e-9 * size
    if active.any():
        _, misfit = nnls(N[active].T, v - x)
    else:
        misfit = float(np.linalg.norm(v - x))
    assert misfit <= 1e-9 * size
    assert abs(x @ (v - x)) <= 1e-9 * size * size


@settings(max_examples=200)
@given(v=arrays(float, 3, elements=st.floats(-1e3, 1e3)), mu=st.floats(0.05, 3.0))
def test_the_projection_is_the_nearest_point_of_the_paraboloid(v, mu):
    """x = P(v) is inside |t|^2 <= mu n; outside, x is on the boundary and v - x = l (2 t, -mu)
    with l >= 0, the optimality conditions of the nearest point."""
    x = project_paraboloid(v[None], np.array([mu]))[0]
    size = max(1.0, float(np.abs(v).max()))
    assert x[0] ** 2 + x[1] ** 2 - mu * x[2] <= 1e-12 * size * size
    if v[0] ** 2 + v[1] ** 2 <= mu * v[2]:
        np.testing.assert_array_equal(x, v)
        return
    assert abs(x[0] ** 2 + x[1] ** 2 - mu * x[2]) <= 1e-9 * size * size
    multiplier = (x[2] - v[2]) / mu
    assert multiplier >= 0
    np.testing.assert_allclose(v[:2] - x[:2], 2 * multiplier * x[:2], atol=1e-9 * size)


@settings(max_examples=200)
@given(v=arrays(float, 3, elements=st.floats(-1e3, 1e3)), mu=st.floats(0.05, 3.0))
def test_the_projection_is_the_nearest_point_of_the_cone(v, mu):
    """x = P(v) is inside |t| <= mu n, and v - x lies in the polar cone (mu |a| <= -b) and is
    orthogonal to x: the optimality conditions of the nearest point of a cone (Moreau)."""
    x = project_cone(v[None], np.array([mu]))[0]
    size = max(1.0, float(np.abs(v).max()))
    assert np.hypot(x[0], x[1]) <= mu * x[2] + 1e-12 * size
    rest = v - x
    assert mu * np.hypot(rest[0], rest[1]) <= -rest[2] + 1e-9 * size
    assert abs(x @ rest) <= 1e-9 * size * size


def test_the_projection_keeps_a_force_inside_and_sends_its_polar_to_zero():
    mu = np.array([0.5, 0.5])
    inside, polar = np.array([0.1, -0.2, 1.0]), np.array([0.5, 0.0, -1.0])
    np.testing.assert_array_equal(project_pyramid(np.stack([inside, polar]), mu, 20), [inside, [0, 0, 0]])


def full_rank_network(problem):
    """The dual network of a drawn grasp whose G has rank 6 (the others are refused, tested below)."""
    assume(np.linalg.cond(problem.G) < 1e8)
    return dual_network(problem)


@settings(max_examples=15)
@given(problem=resistible_grasps(3, 5, frictions=MODELS))
def test_the_reference_optimum_is_an_equilibrium(problem):
    """The reference's multipliers z, whitened (z~ = L' z), are a fixed point: the projection
    processors output the optimal forces and the duals' input is zero."""
    net = full_rank_network(problem)
    ref = reference_solve(problem)
    z_white = np.linalg.solve(net.whiten, np.eye(6)).T @ ref.z
    x = net.forces(z_white)
    assert relative(x, ref.x) <= 1e-7
    assert np.linalg.norm(net.gradient(x, problem.wrench)) <= 1e-7 * problem.force_scale


@settings(max_examples=15)
@given(problem=resistible_grasps(3, 6, frictions=MODELS), momentum=st.booleans())
def test_the_map_settles_to_the_reference_optimum(problem, momentum):
    run = run_dual_map(full_rank_network(problem), momentum=momentum)
    assert run.success, run.message
    assert relative(run.forces, reference_solve(problem).x) <= FORCE_TOL


def dual_value(net, z) -> float:
    """D(z) = 1/2 |x|^2 - z'(G~ x + f~) at x = x(z): the Lagrangian's minimum over the friction sets."""
    x = net.forces(z)
    return float(0.5 * x @ x + z @ net.gradient(x, net.problem.wrench))


@pytest.mark.parametrize("friction", ["pyramid:20", "paraboloid", "cone"])
@pytest.mark.parametrize("seed", range(3))
def test_the_plain_map_climbs_the_dual_function_from_random_starts(seed, friction):
    """Step 1 is 1/L for the dual function: D rises by at least half the squared gradient at every
    step, from starts far from the optimum, and the map reaches the optimum."""
    rng = np.random.default_rng(seed)
    problem = solvable_grasp(rng, 6, friction, "box")
    net = dual_network(problem)
    z = rng.normal(size=6) * 100 * problem.force_scale
    for _ in range(200):
        gradient = net.gradient(net.forces(z), problem.wrench)
        z_next = z + gradient
        assert dual_value(net, z_next) >= dual_value(net, z) + 0.5 * gradient @ gradient - 1e-9 * abs(
            dual_value(net, z)
        )
        z = z_next
    run = run_dual_map(net, z0=z, momentum=False)
    assert run.success, run.message
    assert relative(run.forces, reference_solve(problem).x) <= FORCE_TOL


@pytest.mark.parametrize("friction", ["pyramid:20", "paraboloid", "cone"])
@pytest.mark.parametrize("seed", range(3))
def test_the_map_with_momentum_settles_from_random_starts(seed, friction):
    rng = np.random.default_rng(100 + seed)
    problem = solvable_grasp(rng, 8, friction, "sphere")
    run = run_dual_map(dual_network(problem), z0=rng.normal(size=6) * 30 * problem.force_scale)
    assert run.success, run.message
    assert relative(run.forces, reference_solve(problem).x) <= FORCE_TOL


@pytest.mark.parametrize(
    "m, shape, friction",
    [(4, "box", "pyramid:20"), (12, "cylinder", "pyramid:20"), (6, "sphere", "paraboloid"), (5, "box", "cone")],
)
def test_the_circuit_settles_in_continuous_time(m, shape, friction):
    """The first-order circuit and the second-order one with restart (``momentum``)."""
    rng = np.random.default_rng(m)
    problem = solvable_grasp(rng, m, friction, shape)
    x_star = reference_solve(problem).x
    for momentum in (False, True):
        heard: list[float] = []
        run = settle_dual(
            dual_network(problem), 1000.0, progress=lambda _s, res, h=heard: h.append(res), momentum=momentum
        )
        assert run.success, run.message
        assert relative(run.forces, x_star) <= FORCE_TOL
        assert heard and heard[-1] == run.residual


def test_the_second_order_circuit_never_gains_energy():
    """1/2 |u|^2 - D(z) never rises along the second-order circuit: the damping takes energy out
    and the restart, which discharges u, takes out the rest (sampled every time constant)."""
    problem = solvable_grasp(np.random.default_rng(3), 4, "paraboloid", "sphere")
    net = dual_network(problem)
    state, energies = np.zeros(12), []
    for tau in range(300):
        state, failure = advance_circuit(net, problem.wrench, state, (float(tau), tau + 1.0), 1e-10)
        assert not failure
        energies.append(0.5 * state[6:] @ state[6:] - dual_value(net, state[:6]))
    assert np.all(np.diff(energies) <= 1e-9 * np.abs(energies[:-1]))
    assert energies[-1] < energies[0]


def fingers_underneath(wrench) -> GraspProblem:
    """Three fingers under a plate, pushing up: they cannot pull it down."""
    points = [(0.05, 0.0, -0.01), (-0.03, 0.04, -0.01), (-0.03, -0.04, -0.01)]
    contacts = [Contact.make(p, (0, 0, 1), 0.5) for p in points]
    return GraspProblem(contacts, wrench, "pyramid:8")


def test_a_load_the_grasp_cannot_hold_never_settles():
    net = dual_network(fingers_underneath([0, 0, 5.0, 0, 0, 0]))
    run = run_dual_map(net, max_steps=2000)
    assert run.status == "not_settled" and run.residual > 0.1
    assert settle_dual(net, max_time=500).status == "not_settled"


def test_the_same_plate_held_from_above_settles():
    run = run_dual_map(dual_network(fingers_underneath([0, 0, -5.0, 0, 0, 0])))
    assert run.success, run.message
    np.testing.assert_allclose(run.forces.reshape(3, 3).sum(axis=0), [0, 0, 5.0], atol=1e-8)


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda p: GraspProblem(p.contacts, p.wrench, p.friction, Q=np.diag(np.arange(1.0, 10.0))), "Q"),
        (lambda p: GraspProblem(p.contacts, p.wrench, p.friction, q=np.full(9, 0.1)), "q"),
    ],
)
def test_what_it_does_not_solve_is_refused_by_field(change, field):
    with pytest.raises(ProblemError, match=f"^{field}:"):
        dual_network(change(fingers_underneath([0, 0, -5.0, 0, 0, 0])))


@pytest.mark.parametrize("friction", ["pyramid:8", "paraboloid", "cone"])
def test_a_multiple_of_the_identity_scales_the_forces_not_the_optimum(friction):
    plate = fingers_underneath([0.3, 0, -5.0, 0, 0.01, 0]).with_friction(friction)
    scaled = GraspProblem(plate.contacts, plate.wrench, plate.friction, Q=4 * np.eye(9))
    run = run_dual_map(dual_network(scaled))
    assert run.success, run.message
    assert relative(run.forces, reference_solve(plate).x) <= FORCE_TOL


def test_a_grasp_with_a_rank_deficient_g_is_refused():
    contacts = [Contact.make((0.0, 0.0, -0.01), (0, 0, 1), 0.5), Contact.make((0.0, 0.0, 0.01), (0, 0, -1), 0.5)]
    with pytest.raises(ProblemError, match="^contacts:"):
        dual_network(GraspProblem(contacts, [0, 0, -1.0, 0, 0, 0], "pyramid:8"))


@pytest.mark.parametrize("friction", ["pyramid:20", "paraboloid", "cone"])
def test_solve_runs_the_dual_network_by_default_at_any_size(friction, request):
    """Both float methods; the continuous-time one also past the primal network's 150 integrators
    (m = 8 with pyramid:20 has 190), and no solver runs."""
    rng = np.random.default_rng(8)
    problem = solvable_grasp(rng, 8, friction, "box")
    x_star = reference_solve(problem).x
    request.getfixturevalue("no_solver")
    for method in ("network", "discrete"):
        result = gfonet.solve(problem, method=method)
        assert result.status == "solved", result.message
        assert result.diagnostics["network"] == "dual"
        assert relative(result.forces.ravel(), x_star) <= FORCE_TOL


def test_solve_says_why_it_runs_another_network():
    plate = fingers_underneath([0.3, 0, -5.0, 0, 0.01, 0])
    weighted = GraspProblem(plate.contacts, plate.wrench, plate.friction, Q=np.diag(np.arange(1.0, 10.0)))
    result = gfonet.solve(weighted, method="discrete")
    assert result.status == "solved", result.message
    assert result.diagnostics["network"] != "dual" and "dual network's setup was refused: Q" in result.message


def test_solve_refuses_the_dual_network_where_it_does_not_run():
    plate = fingers_underneath([0.3, 0, -5.0, 0, 0.01, 0])
    weighted = GraspProblem(plate.contacts, plate.wrench, plate.friction, Q=np.diag(np.arange(1.0, 10.0)))
    with pytest.raises(ProblemError, match="^Q:"):
        gfonet.solve(weighted, method="discrete", network="dual")
    with pytest.raises(ProblemError, match="^friction:"):  # the core's dual map: the pyramid only
        gfonet.solve(plate.with_friction("cone"), method="fixed", network="dual")
    with pytest.raises(InputError, match="^network:"):
        gfonet.solve(plate, method="reference", network="dual")
    with pytest.raises(InputError, match="^momentum:"):  # the primal circuit has no second order
        gfonet.solve(plate, method="network", network="improved", momentum=True)


def test_solve_leaves_a_paraboloid_loaded_far_beyond_mu_to_the_primal_networks():
    """At 1e3 N on mu = 0.6 the paraboloid's optimum needs normal forces near 1e6 N: the dual
    network would climb for thousands of steps (circuit.dual_network.PARABOLOID_DUAL_RATIO)."""
    heavy = fingers_underneath([0.3, 0, -1e3, 0, 0.01, 0]).with_friction("paraboloid")
    result = gfonet.solve(heavy, method="discrete")
    assert result.diagnostics.get("network") != "dual"
    assert "dual network's setup was refused: friction" in result.message
    asked = gfonet.solve(heavy, method="discrete", network="dual")  # asked for, it runs (a pure squeeze)
    assert asked.status == "solved" and asked.diagnostics["network"] == "dual"
