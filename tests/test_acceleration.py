"""Momentum with restart on the dual integrators (circuit.acceleration): its fixed points are the
KKT points, it converges from the cold start and from random starts to the reference optimum, and
its dual steps meet the step condition they are derived from.

Oracles: the reference solver (Clarabel) for the optimum, called by the tests only; numpy's
eigenvalues for the step condition.
"""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import examples, random_start

import gfonet
from circuit.acceleration import (
    CONSTANT_X_FACTOR,
    MOMENTUM_STEPS,
    AcceleratedScheme,
    MomentumMap,
    accelerated,
    constant_steps,
    momentum,
)
from circuit.discrete import DiscreteScheme, discrete_step, run_discrete
from circuit.errors import InputError, InputTypeError
from circuit.friction import dense_gradient
from circuit.grasps import real_grasp
from circuit.network import constraint_values, initial_state, split_state
from circuit.preconditioning import design
from circuit.problem import ProblemError
from circuit.reference import reference_solve
from circuit.testing import resistible_grasps
from gfonet.cli import main

MODELS = {"paraboloid": st.just("paraboloid"), "pyramid": st.integers(3, 20).map(lambda k: f"pyramid:{k}")}
FORCE_TOL = 1e-6  # relative force error once the map settled to residual 1e-10


def _designed_grasp(friction, seed):
    """A seeded real grasp whose improved design succeeds and whose reference solve does too."""
    rng = np.random.default_rng(seed)
    while True:
        problem = real_grasp(rng, int(rng.choice((3, 4, 6))), friction, str(rng.choice(("sphere", "box", "cylinder"))))
        try:
            made = design(problem)
        except ProblemError:
            continue
        ref = reference_solve(problem)
        if ref.success:
            return problem, made, ref


def _forces(made, u):
    return made.preconditioner.forces(split_state(made.problem, u)[0])


def test_momentum_grows_from_zero_and_is_held_below_one():
    np.testing.assert_allclose(momentum(np.array([0, 1, 2, 3])), [0, 0, 1 / 4, 2 / 5])
    held = (MOMENTUM_STEPS - 1) / (MOMENTUM_STEPS + 2)
    assert momentum(MOMENTUM_STEPS) == momentum(10 * MOMENTUM_STEPS) == pytest.approx(held)
    assert held < 1


@pytest.mark.parametrize("model", ["paraboloid", "pyramid"])
@settings(max_examples=examples(10), deadline=None)
@given(data=st.data())
def test_the_reference_optimum_is_a_fixed_point_whatever_the_momentum(model, data):
    problem = data.draw(resistible_grasps(min_contacts=2, max_contacts=5, frictions=MODELS[model]))
    ref = reference_solve(problem)
    assert ref.success
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    scale = problem.force_scale
    # any x steps: the fixed points of the map do not depend on them
    stepper = MomentumMap(problem, AcceleratedScheme(rng.uniform(0.05, 2.0, 3 * problem.m)), ref.state)
    stepper.since_restart = np.float64(rng.integers(1, 2 * MOMENTUM_STEPS))  # a momentum near 1
    after = stepper.step(ref.state.copy())
    # with the delay elements holding the state itself the step is a plain step, to rounding ...
    x_star, y_star, _ = split_state(problem, ref.state)
    hx = stepper.x_steps(x_star, np.maximum(y_star, 0))
    g_star = constraint_values(problem.constraints, x_star)
    steps = DiscreteScheme(hx, *stepper.dual_steps(x_star, hx, np.maximum(y_star, 0), g_star))
    plain = discrete_step(problem, ref.state, steps)
    size = max(1.0, float(np.abs(ref.state).max()))
    np.testing.assert_allclose(after, plain, rtol=1e-12, atol=1e-12 * size)
    # ... which leaves the optimum where it is (to the reference's accuracy)
    np.testing.assert_allclose(after, ref.state, rtol=1e-6, atol=1e-6 * size)
    # and a state that is no KKT point is not one: the forces move
    moved = ref.state.copy()
    moved[: 3 * problem.m] += 0.1 * scale
    assert (
        np.abs(MomentumMap(problem, AcceleratedScheme(stepper.step_x), moved).step(moved) - moved).max() > 1e-6 * scale
    )


@pytest.mark.parametrize(
    "friction, seed", [("pyramid:20", 11), ("pyramid:20", 5), ("paraboloid", 11), ("paraboloid", 5)]
)
def test_cold_start_settles_to_the_reference_optimum(friction, seed):
    problem, made, ref = _designed_grasp(friction, seed)
    result = run_discrete(made.problem, accelerated(made), max_steps=60_000, tol=1e-10)
    assert result.success, result.message
    assert np.linalg.norm(_forces(made, result.u) - ref.x) <= FORCE_TOL * np.linalg.norm(ref.x)


@pytest.mark.parametrize("friction", ["pyramid:20", "paraboloid"])
def test_random_starts_settle_to_the_reference_optimum(friction):
    problem, made, ref = _designed_grasp(friction, seed=8)
    rng = np.random.default_rng(9)
    eq = made.problem
    for _ in range(3):
        u0 = random_start(made, rng)
        result = run_discrete(eq, accelerated(made), max_steps=80_000, u0=u0, tol=1e-10)
        assert result.success, result.message
        assert np.linalg.norm(_forces(made, result.u) - ref.x) <= 10 * FORCE_TOL * np.linalg.norm(ref.x)


@pytest.mark.parametrize("friction", ["pyramid:20", "paraboloid"])
def test_the_accelerated_map_needs_fewer_steps_and_restarts_on_the_way(friction):
    problem, made, ref = _designed_grasp(friction, seed=11)
    plain = run_discrete(made.problem, made.scheme(), max_steps=60_000, tol=1e-9)
    fast = run_discrete(made.problem, accelerated(made), max_steps=60_000, tol=1e-9)
    assert plain.success and fast.success
    assert fast.time < plain.time
    stepper = MomentumMap(made.problem, accelerated(made), initial_state(made.problem))
    u = initial_state(made.problem)
    for _ in range(int(fast.time)):
        u = stepper.step(u)
    assert stepper.restarts > 0


@pytest.mark.parametrize("friction", ["pyramid:20", "paraboloid"])
def test_dual_steps_keep_the_scaled_dual_hessian_of_the_rows_in_play_at_most_one(friction):
    # the step condition D^1/2 A H A' D^1/2 <= 1 at random states, A = [J(x); G] over the
    # multiplier rows that move (y^ > 0 or y^ + g(x) > 0) and the equilibrium rows, H the x steps
    problem, made, _ = _designed_grasp(friction, seed=11)
    eq = made.problem
    stepper = MomentumMap(eq, accelerated(made), initial_state(eq))
    np.testing.assert_allclose(stepper.step_x, 1 / np.diag(eq.Q))
    rng = np.random.default_rng(3)
    x_max, y_max, _, _ = made.signal_bound
    for _ in range(5):
        x = rng.uniform(-x_max, x_max, 3 * eq.m)
        y_hat = np.where(rng.uniform(size=eq.n_g) < 0.5, 0.0, rng.uniform(0, y_max, eq.n_g))
        hx = stepper.x_steps(x, y_hat)
        g = constraint_values(eq.constraints, x)
        hy, hz = stepper.dual_steps(x, hx, y_hat, g)
        if friction == "paraboloid":  # the exact x step: 1 / (Q~_ii + 2 y^) on the tangential rows
            np.testing.assert_allclose(hx, 1 / (np.diag(eq.Q) + np.repeat(2 * y_hat, 3) * np.tile([1, 1, 0], eq.m)))
        in_play = (y_hat > 0) | (y_hat + g > 0)
        A = np.vstack([dense_gradient(eq.constraints.grad(x.reshape(eq.m, 3))).T[in_play], eq.G])
        d = np.sqrt(np.concatenate([hy[in_play], hz]))
        scaled = d[:, None] * ((A * hx) @ A.T) * d[None, :]
        assert np.linalg.eigvalsh(scaled).max() <= 1 + 1e-9


def test_run_discrete_refuses_other_schemes_by_name():
    problem, made, _ = _designed_grasp("pyramid:20", seed=11)
    with pytest.raises(InputTypeError, match="scheme"):
        run_discrete(made.problem, "momentum")
    with pytest.raises(ValueError, match="step_x"):
        AcceleratedScheme(np.array([0.1, -0.1, 0.1]))
    with pytest.raises(ValueError, match="step_x"):
        run_discrete(made.problem, AcceleratedScheme(np.ones(5)))


def test_momentum_refuses_the_cone_by_name():
    problem, made, _ = _designed_grasp("cone", seed=11)
    with pytest.raises(ProblemError, match="friction.*cone"):
        run_discrete(made.problem, accelerated(made))
    with pytest.raises(ProblemError, match="friction.*cone"):
        gfonet.solve(problem, method="discrete", network="improved", momentum=True)


def test_solve_refuses_momentum_for_other_methods_by_name():
    problem, _, _ = _designed_grasp("pyramid:20", seed=11)
    with pytest.raises(InputError, match="momentum"):
        gfonet.solve(problem, method="reference", momentum=True)
    with pytest.raises(InputError, match="momentum"):  # continuous time: the dual network's only
        gfonet.solve(problem, method="network", network="improved", momentum=True)
    with pytest.raises(InputTypeError, match="momentum"):
        gfonet.solve(problem, method="discrete", network="improved", momentum="yes")


def test_solve_discrete_with_momentum_matches_the_reference():
    problem, _, ref = _designed_grasp("pyramid:20", seed=11)
    result = gfonet.solve(problem, method="discrete", network="improved", momentum=True)
    assert result.status == "solved", result.message
    assert result.diagnostics["momentum"] is True
    plain = gfonet.solve(problem, method="discrete", network="improved", momentum=False)
    assert result.diagnostics["steps"] < plain.diagnostics["steps"]
    assert np.linalg.norm(np.ravel(result.forces) - ref.x) <= 1e-5 * np.linalg.norm(ref.x)


def test_the_command_runs_the_map_with_momentum(capsys, tmp_path):
    problem, _, ref = _designed_grasp("paraboloid", seed=11)
    path = tmp_path / "grasp.json"
    problem.save(path)
    args = ["solve", str(path), "--method", "discrete", "--network", "improved", "--momentum", "--json"]
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["status"] == "solved"
    forces = np.concatenate([f["local"] for f in report["forces"]])
    assert np.linalg.norm(forces - ref.x) <= 1e-5 * np.linalg.norm(ref.x)


# --- the constant-step momentum map (the fixed-point core's) -----------------------------------


def _constant(problem):
    step_x = 1.0 / np.abs(problem.Q).sum(axis=1)
    return AcceleratedScheme(step_x, constant_steps(problem, step_x))


@settings(max_examples=examples(10), deadline=None)
@given(data=st.data())
def test_the_constant_step_map_has_the_kkt_points_as_fixed_points(data):
    problem = data.draw(resistible_grasps(min_contacts=2, max_contacts=5, frictions=MODELS["pyramid"]))
    ref = reference_solve(problem)
    assert ref.success
    scheme = _constant(problem)
    stepper = MomentumMap(problem, scheme, ref.state)
    stepper.since_restart = np.float64(data.draw(st.integers(1, 2 * MOMENTUM_STEPS)))  # a momentum near 1
    after = stepper.step(ref.state.copy())
    size = max(1.0, float(np.abs(ref.state).max()))
    # with the delay elements holding the state the step is the plain step with the same steps ...
    np.testing.assert_allclose(after, discrete_step(problem, ref.state, scheme.constant), rtol=1e-12, atol=1e-12 * size)
    # ... which leaves the optimum where it is (to the reference's accuracy)
    np.testing.assert_allclose(after, ref.state, rtol=1e-6, atol=1e-6 * size)
    moved = ref.state.copy()
    moved[: 3 * problem.m] += 0.1 * problem.force_scale
    assert np.abs(MomentumMap(problem, scheme, moved).step(moved) - moved).max() > 1e-6 * problem.force_scale


def test_the_constant_dual_steps_keep_the_whole_scaled_dual_hessian_at_most_one():
    # all rows at once: D^1/2 A H A' D^1/2 <= 1 with A = [J; G], so it holds for any rows in play
    _, made, _ = _designed_grasp("pyramid:20", seed=11)
    eq = made.problem
    scheme = accelerated(made, constant=True)
    hx, hy, hz = scheme.constant.per_integrator(eq)
    np.testing.assert_allclose(hx, CONSTANT_X_FACTOR / np.diag(eq.Q))  # a share of the exact x step
    A = np.vstack([dense_gradient(eq.constraints.grad(np.zeros((eq.m, 3)))).T, eq.G])
    d = np.sqrt(np.concatenate([hy, hz]))
    assert np.linalg.eigvalsh(d[:, None] * ((A * hx) @ A.T) * d[None, :]).max() <= 1 + 1e-9


@pytest.mark.parametrize("seed", [11, 5])
def test_the_constant_step_map_settles_from_the_cold_start_to_the_reference(seed):
    problem, made, ref = _designed_grasp("pyramid:20", seed)
    result = run_discrete(made.problem, accelerated(made, constant=True), max_steps=60_000, tol=1e-10)
    assert result.success, result.message
    assert np.linalg.norm(_forces(made, result.u) - ref.x) <= FORCE_TOL * np.linalg.norm(ref.x)


def test_the_constant_step_map_settles_from_random_starts_inside_the_bounds():
    problem, made, ref = _designed_grasp("pyramid:20", seed=8)
    rng = np.random.default_rng(9)
    for _ in range(3):
        result = run_discrete(
            made.problem, accelerated(made, constant=True), max_steps=80_000, u0=random_start(made, rng), tol=1e-10
        )
        assert result.success, result.message
        assert np.linalg.norm(_forces(made, result.u) - ref.x) <= 10 * FORCE_TOL * np.linalg.norm(ref.x)


def test_constant_step_momentum_refuses_the_paraboloid_by_name():
    _, made, _ = _designed_grasp("paraboloid", seed=11)
    with pytest.raises(ProblemError, match="friction.*paraboloid"):
        accelerated(made, constant=True)
    with pytest.raises(ValueError, match="step_y"):
        AcceleratedScheme(np.ones(3), (np.full(3, 2.0), np.ones(6)))
