"""Equation (4), the energy V and the friction models, checked against hand-derived values."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from circuit.discrete import DiscreteScheme, discrete_step, run_discrete
from circuit.friction import Cone, Pyramid
from circuit.network import energy, kkt_residuals, network_jacobian, network_rhs
from circuit.problem import Contact, GraspProblem, paper_example
from circuit.simulate import settle, simulate


def one_contact(friction="paraboloid", mu=0.5):
    # contact at the origin, normal +z: t1 = x, t2 = y, G = [I; 0]
    return GraspProblem((Contact.make([0, 0, 0], [0, 0, 1], mu),), [0.1, 0.2, 0.3, 0, 0, 0], friction)


def test_rhs_by_hand_paraboloid():
    p = one_contact()
    z = np.array([1.0, 1.0, 1.0, 7.0, 8.0, 9.0])
    u = np.concatenate([[1.0, 2.0, 3.0], [0.5], z])
    # g = 1 + 4 - 0.5 * 3 = 3.5, grad g = (2, 4, -0.5)
    dx = -np.array([1, 2, 3]) - 0.5 * np.array([2, 4, -0.5]) + z[:3]
    dy = max(0.5 + 3.5, 0) - 0.5
    dz = -np.array([1, 2, 3, 0, 0, 0]) - np.array([0.1, 0.2, 0.3, 0, 0, 0])
    expected = np.concatenate([dx, [dy], dz])
    np.testing.assert_allclose(network_rhs(p, u, lam=10.0), 10.0 * expected, rtol=1e-15)
    assert energy(p, u) == pytest.approx(0.5 * np.sum(expected**2), rel=1e-15)


def test_rhs_by_hand_pyramid_limiter():
    p = one_contact(Pyramid(4), mu=1.0)
    # facets a = 0, 90, 180, 270 degrees; cos(pi/4) mu = 0.7071...; x = (1, 0, 1)
    c = np.cos(np.pi / 4)
    g = np.array([1 - c, -c, -1 - c, -c])
    y = np.array([0.0, 0.2, 0.0, 0.0])
    u = np.concatenate([[1.0, 0.0, 1.0], y, np.zeros(6)])
    dy = np.maximum(y + g, 0) - y
    np.testing.assert_allclose(network_rhs(p, u)[3:7], dy, rtol=1e-15)
    assert dy[1] == pytest.approx(-0.2)  # the multiplier of a slack facet decays to zero


def test_cone_model_is_inside_coulomb_cone():
    cons = Cone(1e-3).bind(np.array([0.5]), 1.0)
    rng = np.random.default_rng(1)
    x = rng.normal(size=(2000, 1, 3))
    inside_model = cons.g(x)[:, 0, 0] <= 1e-3  # even with a violation up to eps
    tangential = np.hypot(x[:, 0, 0], x[:, 0, 1])
    assert np.all(tangential[inside_model] <= 0.5 * x[inside_model, 0, 2] + 1e-15)


@given(st.floats(0.05, 2.0), st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3))
def test_gradients_match_finite_differences(mu, a, b, c):
    x = np.array([[a, b, c]])
    for model in (one_contact("paraboloid", mu), one_contact("cone", mu), one_contact("pyramid:5", mu)):
        cons = model.constraints
        grad = cons.grad(x)[0]
        h = 1e-6
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            fd = (cons.g(x + e)[0] - cons.g(x - e)[0]) / (2 * h)
            np.testing.assert_allclose(grad[:, j], fd, atol=1e-6 * (1 + abs(a) + abs(b) + abs(c)))


def test_discrete_map_keeps_y_nonnegative_and_fixes_equilibria():
    p = paper_example()
    scheme = DiscreteScheme(0.2, 1.0, 0.2)
    rng = np.random.default_rng(0)
    u = 0.3 * rng.normal(size=(50, p.state_size))
    u[:, 9:12] = np.abs(u[:, 9:12])
    for _ in range(20):
        u = discrete_step(p, u, scheme)
        assert np.all(u[:, 9:12] >= 0)
    star = settle(p).u
    np.testing.assert_allclose(discrete_step(p, star, scheme), star, atol=1e-9)


def test_a_diverging_map_is_reported_with_a_finite_state():
    # steps far beyond the stable range: the map runs away within a few steps
    p = paper_example()
    result = run_discrete(p, DiscreteScheme(50.0, 1.0, 50.0), max_steps=1000)
    assert result.status == "not_settled" and not result.success
    assert "diverged" in result.message
    assert np.all(np.isfinite(result.u)) and result.time < 1000


def test_unresistible_load_is_reported_not_converged():
    # one contact pushing along +z cannot hold a load that pushes the object along +z
    p = GraspProblem((Contact.make([0, 0, 0], [0, 0, 1], 0.5),), [0, 0, 1.0, 0, 0, 0])
    result = settle(p, max_time=200)
    assert result.status == "not_settled"
    assert not result.success
    # the network trades equilibrium error against friction violation; neither goes to zero
    assert max(result.kkt.equilibrium, result.kkt.friction) > 0.1
    assert "may not resist" in result.message


def test_bad_simulation_arguments():
    p = paper_example()
    with pytest.raises(ValueError, match="lam"):
        simulate(p, (0, 1), lam=0)
    u0 = np.zeros(p.state_size)
    u0[10] = -1
    with pytest.raises(ValueError, match="u0"):
        simulate(p, (0, 1), u0=u0)
    with pytest.raises(ValueError, match="u0"):
        simulate(p, (0, 1), u0=np.zeros(3))
    with pytest.raises(ValueError, match="step_y"):
        DiscreteScheme(0.1, 1.5, 0.1)


def test_kkt_residuals_at_settled_paper_example():
    p = paper_example()
    r = settle(p)
    assert r.success
    k = kkt_residuals(p, r.u)
    assert k.worst < 1e-9


def test_settle_survives_an_lsoda_stall_on_the_cone_vertex():
    # a finger on top that the optimum leaves unloaded sits at the smoothed cone's vertex, where
    # LSODA crawls (over STALL_CALLS calls in a chunk); settle redoes that chunk with BDF
    mu = 0.5
    contacts = (
        Contact.make([-1, 0, 0], [1, 0, 0], mu),
        Contact.make([1, 0, 0], [-1, 0, 0], mu),
        Contact.make([0, 0, 1], [0, 0, -1], mu),
    )
    problem = GraspProblem(contacts, [0, 0, -3, 0, 0, 0], "cone")
    result = settle(problem)
    assert result.success, result.message
    # by hand (exact cone): each squeezing finger lifts 1.5 N and presses 1.5 / mu = 3 N
    x = result.u[:9].reshape(3, 3)
    np.testing.assert_allclose(np.abs(x[:2, 1:]), [[1.5, 3.0], [1.5, 3.0]], rtol=1e-4)


@pytest.mark.parametrize("friction", ["paraboloid", "cone", "pyramid:5"])
def test_the_exact_jacobian_matches_central_differences_of_the_rhs(friction):
    # away from the limiter's kinks, where the rhs is smooth: random states with y >= 0
    rng = np.random.default_rng(7)
    problem = paper_example(friction=friction)
    n_x, n_g = 3 * problem.m, problem.n_g
    for _ in range(5):
        u = rng.normal(size=problem.state_size)
        u[n_x : n_x + n_g] = np.abs(u[n_x : n_x + n_g])
        h = 1e-6
        columns = [
            (network_rhs(problem, u + h * e) - network_rhs(problem, u - h * e)) / (2 * h) for e in np.eye(u.size)
        ]
        np.testing.assert_allclose(network_jacobian(problem, u), np.array(columns).T, atol=1e-7)


def test_a_sixteen_contact_pyramid_ring_settles_with_the_exact_jacobian():
    # 16 contacts on a ring, pyramid:3 (102 states): with finite-difference Jacobians LSODA and
    # BDF stalled at 2,550 time constants after 25 s; given the Jacobian it settles
    angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    contacts = tuple(Contact.make([np.cos(a), np.sin(a), 0], [-np.cos(a), -np.sin(a), 0], 0.5) for a in angles)
    problem = GraspProblem(contacts, [0, 0, 1, 0, 0, 0], "pyramid:3")
    result = settle(problem)
    assert result.success, result.message
    assert kkt_residuals(problem, result.u).worst < 1e-9
