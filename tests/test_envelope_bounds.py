"""Bounds from the load envelope (circuit.preconditioning.envelope_bounds, docs/float_model.md,
"Bounds from the envelope"): they hold for every load of the envelope, the design exists on grasps
that hold their envelope, and a grasp that cannot hold it is refused by name.

Oracles: the reference solver (Clarabel, refined) for the optimum and the multipliers at loads
sampled inside the envelope and on its boundary, and for whether a load can be held at all
(``can_resist``); for the squeezing direction, the least-norm internal force computed here by
least squares (any internal force is a candidate the linear program must beat); for the polytope
around the envelope, its support function in random directions.
"""

import numpy as np
import pytest

from circuit.envelope import LoadEnvelope
from circuit.grasps import SHAPES, real_grasp
from circuit.network import split_state
from circuit.preconditioning import (
    BALL_STRETCH,
    BALL_VERTICES,
    _pushed_inside,
    design,
    envelope_bounds,
    envelope_vertices,
    internal_force,
)
from circuit.problem import Contact, GraspProblem, ProblemError
from circuit.reference import ReferenceSolverError, approximate_forces, can_resist, reference_solve

MODELS = ("paraboloid", "cone", "pyramid:20")
BOUND_SLACK = 1e-9  # relative: the reference's own rounding
FACES = np.vstack([np.eye(3), -np.eye(3)])
TETRAHEDRON = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3)


def _grasps(friction, count, seed):
    """Seeded real grasps (m = 3 to 8) whose envelope bounds can be constructed."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        problem = real_grasp(rng, int(rng.choice((3, 4, 6, 8))), friction, str(rng.choice(SHAPES)))
        try:
            out.append((problem, envelope_bounds(problem)))
        except ProblemError:
            continue
    return out


def _envelope_loads(envelope, rng, count):
    """Loads on the envelope's boundary (both parts at their largest) and inside it."""
    for k in range(count):
        f, t = rng.normal(size=3), rng.normal(size=3)
        force, torque = (1.0, 1.0) if k % 2 == 0 else rng.uniform(0, 1, size=2)
        yield np.r_[
            force * envelope.max_force * f / np.linalg.norm(f), torque * envelope.max_torque * t / np.linalg.norm(t)
        ]


def _probes(envelope):
    """The 36 boundary loads +-max_force e_i with +-max_torque e_j: if the reference holds all of
    them it holds every load of the envelope for a cone model (their convex cone is all of R^6)."""
    return [np.r_[envelope.max_force * f, envelope.max_torque * t] for f in FACES for t in FACES]


def _checked_against_reference(problem, bounds, rng) -> int:
    """Check ``bounds`` against the reference optimum at 8 loads of the problem's envelope (on its
    boundary and inside); returns how many loads had an oracle."""
    checked = 0
    for wrench in _envelope_loads(problem.design_envelope, rng, 8):
        try:
            ref = reference_solve(problem.with_wrench(wrench))
        except ReferenceSolverError:  # Clarabel short of its tolerance: no oracle for this load
            continue
        assert ref.success  # the construction showed every envelope load feasible
        x = ref.x.reshape(problem.m, 3)
        y = split_state(problem, ref.state)[1].reshape(problem.m, -1).max(axis=1)
        assert np.linalg.norm(ref.x) <= bounds.force * (1 + BOUND_SLACK)
        assert np.all(y <= bounds.multiplier * (1 + BOUND_SLACK))
        assert np.all(np.hypot(x[:, 0], x[:, 1]) <= bounds.tangential * (1 + BOUND_SLACK))
        checked += 1
    return checked


@pytest.mark.parametrize("friction", MODELS)
def test_bounds_hold_at_loads_sampled_in_the_envelope(friction):
    rng = np.random.default_rng(5)
    checked = sum(_checked_against_reference(problem, bounds, rng) for problem, bounds in _grasps(friction, 3, seed=17))
    assert checked >= 20


@pytest.mark.parametrize("friction", ["cone", "pyramid:20"])
def test_a_cone_grasp_that_holds_its_envelope_gets_a_design(friction):
    rng = np.random.default_rng(23)
    held = 0
    while held < 4:
        problem = real_grasp(rng, int(rng.choice((3, 4, 6))), friction, str(rng.choice(SHAPES)))
        if not all(can_resist(problem.with_wrench(load)) for load in _probes(problem.design_envelope)):
            continue
        held += 1
        made = design(problem)
        assert made.bounds.force > 0


def _tetrahedral_grasp(envelope):
    """Four fingertips at the corners of a tetrahedron on a 4 cm sphere, pressing to its centre."""
    contacts = [Contact.make(0.04 * d, -d, 0.6) for d in TETRAHEDRON]
    return GraspProblem(contacts, [0, 0, -1.0, 0, 0, 0], "paraboloid", envelope=envelope)


def _box_grasp(envelope):
    """Six fingertips, one on each face of an 8 cm cube, each 1 cm off the face's centre."""
    contacts = [Contact.make(0.04 * a + 0.01 * np.roll(a, 1), -a, 0.6) for a in FACES]
    return GraspProblem(contacts, [0, 0, -1.0, 0, 0, 0], "paraboloid", envelope=envelope)


def test_the_paraboloid_design_holds_a_heavy_envelope_of_a_tetrahedral_grasp():
    problem = _tetrahedral_grasp(LoadEnvelope(30.0, 0.3))
    assert all(can_resist(problem.with_wrench(load)) for load in _probes(problem.design_envelope))
    bounds = design(problem).bounds
    for wrench in _envelope_loads(problem.design_envelope, np.random.default_rng(1), 6):
        ref = reference_solve(problem.with_wrench(wrench))
        assert np.linalg.norm(ref.x) <= bounds.force


def test_a_grasp_that_cannot_hold_its_envelope_is_refused_naming_the_envelope():
    light, heavy = _box_grasp(LoadEnvelope(3.0, 0.05)), _box_grasp(LoadEnvelope(30.0, 0.3))
    assert design(light).bounds.force > 0
    # the reference finds a load of the heavy envelope that nothing holds
    assert not all(can_resist(heavy.with_wrench(load)) for load in _probes(heavy.design_envelope))
    with pytest.raises(ProblemError, match=r"^envelope: .*not shown to hold"):
        design(heavy)


@pytest.mark.parametrize("friction", MODELS)
def test_a_grasp_that_cannot_squeeze_is_refused_naming_the_contacts(friction):
    # three fingers pressing from below: nothing opposes them, so no upward load is held
    contacts = [Contact.make([np.cos(a), np.sin(a), -1.0], [0, 0, 1], 0.5) for a in (0, 2.1, 4.2)]
    problem = GraspProblem(contacts, [0, 0, -1.0, 0, 0, 0], friction, envelope=LoadEnvelope(1.0, 0.1))
    assert not can_resist(problem.with_wrench([0, 0, 1.0, 0, 0, 0]))
    with pytest.raises(ProblemError, match=r"^contacts: "):
        envelope_bounds(problem)


def _least_norm_internal_force(problem):
    """The least-norm w with G w = 0 and every normal component 1 (the squeeze used before)."""
    m = problem.m
    normals = np.zeros((m, 3 * m))
    normals[np.arange(m), 3 * np.arange(m) + 2] = 1.0
    A = np.vstack([problem.G, normals])
    w, *_ = np.linalg.lstsq(A, np.r_[np.zeros(6), np.ones(m)], rcond=None)
    return w.reshape(m, 3)


@pytest.mark.parametrize("friction", ["cone", "pyramid:20"])
def test_the_squeeze_has_at_least_the_least_norm_internal_forces_margin(friction):
    for problem, _ in _grasps(friction, 4, seed=31):
        w = internal_force(problem).reshape(problem.m, 3)
        np.testing.assert_allclose(problem.G @ w.ravel(), 0, atol=1e-9)
        assert w[:, 2].max() <= 1 + 1e-9
        mu = problem.mu * (np.cos(np.pi / 20) if friction == "pyramid:20" else 1.0)
        margin = (mu * w[:, 2] - np.hypot(w[:, 0], w[:, 1])).min()
        other = _least_norm_internal_force(problem)
        other_margin = (mu * other[:, 2] - np.hypot(other[:, 0], other[:, 1])).min() / other[:, 2].max()
        # the program's polygon is inscribed in the circle: its optimum is within cos(pi/16) of the circle's
        assert margin >= np.cos(np.pi / 16) * other_margin - 1e-9
        assert margin > 0


def test_the_paraboloid_squeeze_is_at_least_as_flat_as_the_least_norm_one():
    for problem, _ in _grasps("paraboloid", 4, seed=31):
        w = internal_force(problem).reshape(problem.m, 3)
        np.testing.assert_allclose(problem.G @ w.ravel(), 0, atol=1e-9)
        assert w[:, 2].min() >= 1 - 1e-9
        flatness = (np.hypot(w[:, 0], w[:, 1]) / np.sqrt(problem.mu)).max()
        other = _least_norm_internal_force(problem)
        assert flatness <= (np.hypot(other[:, 0], other[:, 1]) / np.sqrt(problem.mu)).max() / np.cos(np.pi / 16)


@pytest.mark.parametrize("coarse", [False, True])
def test_the_polytope_around_a_ball_contains_it(coarse):
    rng = np.random.default_rng(2)
    directions = rng.normal(size=(20_000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    # ... and the icosahedron's face normals (the face centres), where its support is smallest
    directions = np.vstack([directions, np.eye(3), -np.eye(3), BALL_VERTICES[12:]])
    vertices = envelope_vertices(LoadEnvelope(1.0, 0.0), coarse=coarse)[:, :3]
    assert len(vertices) == (12 if coarse else 32)
    # a polytope contains the unit ball exactly when its support function is >= 1 in every direction
    support = (directions @ vertices.T).max(axis=1)
    assert support.min() >= 1 - 1e-12
    assert support.min() <= 1 + 1e-9 if coarse else BALL_STRETCH < 1.1  # and it is not much larger


@pytest.mark.parametrize("friction", ["cone", "pyramid:20"])
def test_bounds_solved_at_the_vertices_hold_and_are_tighter(friction):
    # the optimum's objective at each vertex of the coarse polytope (the reference's forces, pushed
    # inside the friction limit) instead of the constructed forces': measured 0.35, 0.56 and 0.81
    # times the constructed force bound on these grasps (3x-nominal envelopes), cone and pyramid:20
    rng = np.random.default_rng(5)
    checked = tighter = 0
    for problem, constructed in _grasps(friction, 3, seed=17):
        solved = envelope_bounds(problem, solve_vertices=True)
        assert solved.force <= constructed.force
        tighter += solved.force <= 0.7 * constructed.force
        checked += _checked_against_reference(problem, solved, rng)
    assert checked >= 20 and tighter >= 2


@pytest.mark.parametrize("friction", ["cone", "pyramid:20"])
def test_a_solvers_forces_pushed_inside_balance_the_load_within_friction(friction):
    # forces that balance the load but stand a little outside some contact's friction limit (as a
    # solver's may, to its tolerance): moved back along the squeeze they balance the load exactly
    # and lie inside every contact's limit, moved by a small share of the forces (measured: 1e-8)
    problem, _ = _grasps(friction, 1, seed=29)[0]
    w = internal_force(problem)
    x = approximate_forces(problem)
    step = 1e-9 * problem.force_scale / np.linalg.norm(w)
    while problem.constraints.g((x - step * w).reshape(-1, 3)).max() <= 0:
        step *= 2
    outside = x - step * w
    pushed = _pushed_inside(problem, outside, w)
    assert np.abs(problem.G @ pushed + problem.wrench).max() <= 1e-12 * problem.force_scale
    assert np.all(problem.constraints.g(pushed.reshape(-1, 3)) <= 0)
    assert np.linalg.norm(pushed - outside) <= 1e-6 * np.linalg.norm(x)
    assert _pushed_inside(problem, x + 1e-3 * problem.force_scale, w) is None  # a load it does not balance
