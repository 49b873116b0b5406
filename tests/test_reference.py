"""The reference solvers (circuit/reference.py) against hand-derived optima, first-principles KKT
checks, SLSQP, ECOS, optimality certificates, and grasps that cannot resist their load."""

import ecos
import numpy as np
import pytest
import scipy.sparse as sp
from support import LONG, PAPER_NORMAL, PAPER_T

from circuit.friction import Cone
from circuit.grasps import SHAPES, real_grasp
from circuit.network import kkt_residuals, network_rhs
from circuit.problem import Contact, GraspProblem, paper_example
from circuit.reference import can_resist, general_solve, reference_solve

MODELS = ("paraboloid", "cone", "pyramid:20")
THETAS = (0.0, 0.7, 2.0, 3.5, 5.5)
RANDOM_COUNT = 100 if LONG else 12  # random grasps per test


# --- first principles: equilibrium and KKT written out here, from docs/mathematics.md section 1 ----------
def wrench_applied(problem, x):
    """sum_i (F_i; p_i x F_i), F_i = R_i x_i in the object frame."""
    total = np.zeros(6)
    for contact, xi in zip(problem.contacts, x.reshape(-1, 3)):
        force = contact.frame @ xi
        total[:3] += force
        total[3:] += np.cross(contact.position, force)
    return total


def constraints_and_gradients(problem, x):
    """Per contact lists of (g_ij, grad g_ij) for the reference's models (cone: |t| - mu x3)."""
    name = problem.friction.name
    rows = []
    for mu, (t1, t2, n) in zip(problem.mu, x.reshape(-1, 3)):
        if name == "paraboloid":
            rows.append([(t1**2 + t2**2 - mu * n, np.array([2 * t1, 2 * t2, -mu]))])
        elif name == "cone":
            r = np.hypot(t1, t2)
            rows.append([(r - mu * n, np.array([t1 / r, t2 / r, -mu]) if r > 0 else None)])
        else:
            k = int(name.split(":")[1])
            facets = []
            for j in range(k):
                normal = np.array([np.cos(2 * np.pi * j / k), np.sin(2 * np.pi * j / k), -mu * np.cos(np.pi / k)])
                facets.append((normal @ [t1, t2, n], normal))
            rows.append(facets)
    return rows


def check_kkt(problem, solution, tol):
    """Assert the KKT conditions of solution (x, y, z) from first principles, relative to the size
    of the terms: G x = -f_ext, g <= 0, y >= 0, y g = 0, Q x + q + grad_g y - G' z = 0 (at a
    zero-force contact of the exact cone, with the best subgradient (s, -mu), |s| <= 1)."""
    x, y, z = solution.x, solution.y, solution.z
    f = problem.force_scale
    size = f + np.abs(y).max() * max(1.0, f) + np.abs(z).max()
    np.testing.assert_allclose(wrench_applied(problem, x), -problem.wrench, rtol=0, atol=tol * f)
    rows = constraints_and_gradients(problem, x)
    k = len(rows[0])
    y = y.reshape(-1, k)
    assert np.all(y >= -tol * size)
    residual = problem.Q @ x + problem.q - problem.G.T @ z
    for i, facets in enumerate(rows):
        block = residual[3 * i : 3 * i + 3].copy()
        for j, (g, grad) in enumerate(facets):
            assert g <= tol * size, f"contact {i} constraint {j} violated: g = {g}"
            assert abs(y[i, j] * g) <= tol * size, f"contact {i} constraint {j}: y g = {y[i, j] * g}"
            if grad is None:  # exact cone at t = 0: the tangential part needs |r_t| <= y
                block[2] -= problem.mu[i] * y[i, j]
                block[:2] = [max(np.hypot(*block[:2]) - y[i, j], 0.0), 0.0]
            else:
                block += y[i, j] * grad
        assert np.linalg.norm(block) <= tol * size, f"contact {i}: stationarity residual {block}"


# --- the paper's example at theta = 0, by hand -------------------------------------------------
# Load 0.988 N along +z. Contacts 1 and 3 (faces y = +-1) balance the torque about x only with
# equal z-forces, contact 2 cannot carry z-force (it would need a y-torque nobody else makes), so
# each of contacts 1 and 3 carries T = 0.494 N tangentially (along t2 = +z at contact 1, -z at
# contact 3) and contact 2 nothing. The least normal force N then makes the contact friction
# constraint active: paraboloid T^2 = mu N, cone T = mu N, pyramid:20 T = mu cos(pi/20) N
# (t2 is the facet normal a_5 = 90 deg at contact 1 and a_15 = 270 deg at contact 3).
@pytest.mark.parametrize("model, normal_force", sorted(PAPER_NORMAL.items()))
def test_paper_example_theta_zero_by_hand(model, normal_force):
    solution = reference_solve(paper_example(model, 0.0))
    assert solution.status == "optimal" and solution.refined
    expected = np.array([0, -PAPER_T, normal_force, 0, 0, 0, 0, PAPER_T, normal_force])
    np.testing.assert_allclose(solution.x, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(solution.x), np.sqrt(2 * (PAPER_T**2 + normal_force**2)), rtol=1e-12)
    assert solution.objective == pytest.approx(PAPER_T**2 + normal_force**2, rel=1e-12)
    k = solution.y.size // 3
    assert np.all(solution.y.reshape(3, k)[[0, 2]].max(axis=1) > 0)  # contacts 1, 3 press on their limit


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("theta", THETAS)
def test_paper_example_satisfies_kkt_from_first_principles(model, theta):
    problem = paper_example(model, theta)
    solution = reference_solve(problem)
    assert solution.status == "optimal" and solution.refined, solution.message
    assert solution.kkt.worst < 1e-12
    check_kkt(problem, solution, 1e-12)


@pytest.mark.parametrize("model", ("paraboloid", "pyramid:20"))
def test_reference_state_is_an_equilibrium_of_the_network(model):
    # The network's friction code (circuit/friction.py) is independent of the reference's models:
    # the same g, the same multiplier order, the same signs make the reference a fixed point.
    problem = paper_example(model, 1.1)
    solution = reference_solve(problem)
    assert np.abs(network_rhs(problem, solution.state)).max() < 1e-12
    assert kkt_residuals(problem, solution.state).worst < 1e-12


def test_refinement_beats_the_interior_point_answer():
    # Contact 2 carries no force: a degenerate vertex where the IPM converges slowly.
    problem = paper_example("paraboloid", 0.0)
    raw = reference_solve(problem, refine=False)
    refined = reference_solve(problem)
    assert not raw.refined and refined.refined
    assert raw.kkt.worst > 1e-9 > 1e-13 > refined.kkt.worst
    assert np.abs(raw.x[3:6]).max() > 1e-7  # the IPM's contact 2 is visibly not at zero
    assert np.abs(refined.x[3:6]).max() < 1e-15
    np.testing.assert_allclose(raw.x, refined.x, atol=1e-3)


@pytest.mark.parametrize("model", MODELS)
def test_interior_point_answer_alone_is_a_kkt_point_to_ipm_accuracy(model):
    # Without refinement the multipliers come straight from Clarabel's duals: their conversion to
    # our signs and units must already satisfy the KKT conditions to the IPM's accuracy.
    for theta in (0.7, 3.5):
        problem = paper_example(model, theta)
        raw = reference_solve(problem, refine=False)
        assert raw.status == "optimal" and not raw.refined
        assert raw.kkt.worst < 1e-4
        check_kkt(problem, raw, 1e-4)


def test_general_solver_rejects_a_bad_start():
    problem = paper_example("paraboloid", 0.0)
    with pytest.raises(ValueError, match="x0: expected 9"):
        general_solve(problem, x0=np.zeros(8))
    with pytest.raises(ValueError, match="x0: contains NaN"):
        general_solve(problem, x0=np.full(9, np.nan))


def test_cone_reference_is_homogeneous_in_the_load():
    # Coulomb's cone and the pyramid are cones: scaling the load scales the optimal forces.
    for model in ("cone", "pyramid:20"):
        problem = paper_example(model, 0.9)
        base = reference_solve(problem).x
        for factor in (1e-3, 250.0):
            scaled = reference_solve(problem.with_wrench(factor * problem.wrench)).x
            np.testing.assert_allclose(scaled, factor * base, rtol=0, atol=1e-11 * factor)


# --- random grasps, compared with SLSQP and ECOS ------------------------------------------------
def random_problems(model, count, seed):
    """Seeded random grasps on spheres: 3 to 5 contacts, inward normals, random mu, and a load made
    by admissible forces (so it can be resisted); about one contact in five is unloaded."""
    rng = np.random.default_rng(seed)
    problems = []
    while len(problems) < count:
        m = int(rng.integers(3, 6))
        radius = rng.uniform(0.1, 1.0)
        contacts = []
        for _ in range(m):
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            contacts.append(Contact.make(radius * u, -u, rng.uniform(0.2, 1.2)))
        problem = GraspProblem(tuple(contacts), np.zeros(6), model)
        forces = np.zeros((m, 3))
        for i, mu in enumerate(problem.mu):
            if rng.random() < 0.2:
                continue
            normal = rng.uniform(0.2, 2.0)
            limit = np.sqrt(mu * normal) if model == "paraboloid" else mu * np.cos(np.pi / 8) * normal
            tangential = rng.uniform(0, 0.9) * limit
            angle = rng.uniform(0, 2 * np.pi)
            forces[i] = [tangential * np.cos(angle), tangential * np.sin(angle), normal]
        if not forces.any():
            continue
        problems.append(problem.with_wrench(-wrench_applied(problem, forces.ravel())))
    return problems


@pytest.mark.parametrize("model", ("paraboloid", "cone", "pyramid:8"))
def test_random_grasps_refined_and_kkt(model):
    for problem in random_problems(model, RANDOM_COUNT, seed=7):
        solution = reference_solve(problem)
        assert solution.status == "optimal" and solution.refined, solution.message
        check_kkt(problem, solution, 1e-11)


@pytest.mark.parametrize("model", MODELS)
def test_reference_agrees_with_slsqp(model):
    paper = [paper_example(model, theta) for theta in THETAS]
    random = random_problems(model, RANDOM_COUNT // 2, seed=11)
    certified = 0
    for index, problem in enumerate(paper + random):
        reference = reference_solve(problem)
        general = general_solve(problem)
        # SLSQP must solve the paper's example. On random grasps its line search sometimes stops
        # without certifying an answer (the exact cone is not differentiable at an unloaded
        # contact; near-degenerate grasps): those are counted, the certified ones must agree.
        if index < len(paper):
            assert general.success, general.message
        if not general.success:
            continue
        certified += 1
        # SLSQP stops at ftol = 1e-14 on the objective: forces good to about 1e-7 of the scale
        np.testing.assert_allclose(general.x, reference.x, rtol=0, atol=1e-6 * problem.force_scale)
        assert general.objective >= reference.objective - 1e-9 * problem.force_scale**2
    assert certified >= len(paper) + len(random) // 2  # measured: 85-100 % of random grasps


def ecos_coulomb(problem):
    """minimise tau + q'x  s.t.  |(L'x, tau - 1/2)| <= tau + 1/2 (i.e. x'Qx/2 <= tau, Q = L L'),
    |t_i| <= mu_i x_i3, G x = -f_ext; variables (x, tau). Returns x."""
    n = 3 * problem.m
    L = np.linalg.cholesky(problem.Q)
    objective_cone = np.zeros((n + 2, n + 1))
    objective_cone[0, n] = -1
    objective_cone[1 : n + 1, :n] = -L.T
    objective_cone[n + 1, n] = -1
    rows, h, sizes = [objective_cone], [np.r_[0.5, np.zeros(n), -0.5]], [n + 2]
    for i, mu in enumerate(problem.mu):
        block = np.zeros((3, n + 1))
        block[0, 3 * i + 2] = -mu
        block[1, 3 * i] = block[2, 3 * i + 1] = -1
        rows.append(block)
        h.append(np.zeros(3))
        sizes.append(3)
    result = ecos.solve(
        np.r_[problem.q, 1.0],
        sp.csc_matrix(np.vstack(rows)),
        np.concatenate(h),
        {"l": 0, "q": sizes},
        sp.csc_matrix(np.hstack([problem.G, np.zeros((6, 1))])),
        -problem.wrench,
        verbose=False,
        abstol=1e-10,
        reltol=1e-10,
        feastol=1e-10,
    )
    assert result["info"]["exitFlag"] == 0, result["info"]["infostring"]
    return result["x"][:n]


def test_cone_reference_agrees_with_ecos():
    problems = [paper_example("cone", theta) for theta in THETAS] + random_problems("cone", RANDOM_COUNT, seed=3)
    for problem in problems:
        reference = reference_solve(problem)
        x = ecos_coulomb(problem)
        # ECOS's answer is good to ~1e-9 in the objective but only to about its square root in
        # x where a contact is unloaded (the paper's example at theta = 0).
        np.testing.assert_allclose(x, reference.x, rtol=0, atol=2e-5 * problem.force_scale)
        objective = 0.5 * x @ problem.Q @ x + problem.q @ x
        assert objective == pytest.approx(reference.objective, abs=1e-8 * problem.force_scale**2)


# --- degenerate pyramid grasps: an optimality certificate ---------------------------------------
def duality_gap(problem, x, y, z):
    """P(x) - d(y, z) for the pyramid's QP, from weak duality. The Lagrangian
    L = P(x) + y' g(x) - z' (G x + f_ext), g(x) = N x, is least over x at Q x = w = G'z - N'y - q,
    where it is d(y, z) = -1/2 w' Q^-1 w - z' f_ext <= P* for every y >= 0. G and N are built here
    (wrench_applied, constraints_and_gradients); y is clipped at 0 so that (y, z) is a dual point."""
    n = 3 * problem.m
    G = np.column_stack([wrench_applied(problem, e) for e in np.eye(n)])
    N = np.zeros((y.size, n))
    k = y.size // problem.m
    for i, facets in enumerate(constraints_and_gradients(problem, x)):
        for j, (_, normal) in enumerate(facets):
            N[k * i + j, 3 * i : 3 * i + 3] = normal
    w = G.T @ z - N.T @ np.maximum(y, 0.0) - problem.q
    dual = -0.5 * w @ np.linalg.solve(problem.Q, w) - z @ problem.wrench
    return 0.5 * x @ problem.Q @ x + problem.q @ x - dual


# Seeded grasps of the convergence benchmark (its draw: generator 2026 + m, the shapes in turn):
# dozens of facets are within Clarabel's default accuracy of being active; its default answer is
# 3.1e-5 and 7.0e-5 from the optimum in the forces, and no active-set guess from it refines.
@pytest.mark.parametrize("m, draws", ((16, 9), (30, 13)))
def test_degenerate_pyramid_grasp_is_certified_optimal(m, draws):
    rng = np.random.default_rng(2026 + m)
    for drawn in range(1, draws + 1):
        problem = real_grasp(rng, m, "pyramid:20", SHAPES[drawn % len(SHAPES)])
    solution = reference_solve(problem)
    assert solution.status == "optimal", solution.message
    f = problem.force_scale
    np.testing.assert_allclose(wrench_applied(problem, solution.x), -problem.wrench, rtol=0, atol=1e-12 * f)
    worst_facet = max(g for facets in constraints_and_gradients(problem, solution.x) for g, _ in facets)
    assert worst_facet <= 1e-12 * f
    # x feasible: 1/2 lam_min(Q) |x - x*|^2 <= P(x) - P* <= gap (P strongly convex, x* optimal)
    gap = duality_gap(problem, solution.x, solution.y, solution.z)
    bound = np.sqrt(2 * max(gap, 0.0) / np.linalg.eigvalsh(problem.Q)[0])
    assert bound <= 1e-7 * np.linalg.norm(solution.x), f"forces certified only to {bound:.1e} (gap {gap:.1e})"
    assert solution.refined, solution.message


# --- grasps that cannot resist their load ---------------------------------------------------
def single_contact(wrench, mu=0.5, friction="cone"):
    """One finger at the origin pressing along +z into the object; its frame is the identity."""
    contact = Contact.make([0, 0, 0], [0, 0, 1], mu, tangent=[1, 0, 0])
    return GraspProblem((contact,), wrench, friction)


@pytest.mark.parametrize("model", MODELS)
def test_a_finger_cannot_pull(model):
    # f_ext = +z on the object: equilibrium needs the finger force (0, 0, -1), a pull.
    problem = single_contact([0, 0, 1, 0, 0, 0], friction=model)
    assert reference_solve(problem).status == "infeasible"
    assert not can_resist(problem)
    # and pushing works: the finger force (0, 0, 1) balances f_ext = -z
    pushing = problem.with_wrench([0, 0, -1, 0, 0, 0])
    assert can_resist(pushing)
    solution = reference_solve(pushing)
    assert solution.status == "optimal"
    np.testing.assert_allclose(solution.x, [0, 0, 1], atol=1e-12)


@pytest.mark.parametrize("model", MODELS)
def test_collinear_contacts_cannot_resist_torque_about_their_line(model):
    # Points on the x axis: p x F has no x component whatever F is.
    contacts = tuple(Contact.make([a, 0, 0], [0, 0, 1], 0.8) for a in (-1.0, 0.0, 1.0))
    problem = GraspProblem(contacts, [0, 0, -1, 0.05, 0, 0], model)
    solution = reference_solve(problem)
    assert solution.status == "infeasible" and solution.x is None and solution.kkt is None
    assert "infeasible" in solution.message
    assert not can_resist(problem)
    with pytest.raises(ValueError, match="infeasible"):
        _ = solution.state
    # without the torque the same grasp holds the load
    assert can_resist(problem.with_wrench([0, 0, -1, 0, 0, 0]))


def test_friction_limits_differ_between_models():
    # Finger force forced to (3, 0, 10) N by equilibrium, mu = 0.5:
    #   cone:       3 <= 0.5 * 10 = 5                       holds
    #   paraboloid: 3^2 = 9 <= 0.5 * 10 = 5                 fails (the paraboloid depends on units)
    #   pyramid:4:  facet a = 0: 3 <= 0.5 cos(pi/4) 10 = 3.54   holds
    wrench = [-3, 0, -10, 0, 0, 0]
    assert can_resist(single_contact(wrench, friction="cone"))
    assert not can_resist(single_contact(wrench, friction="paraboloid"))
    assert reference_solve(single_contact(wrench, friction="paraboloid")).status == "infeasible"
    assert can_resist(single_contact(wrench, friction="pyramid:4"))
    # Tangential 4 N: inside the cone (4 <= 5) but outside the inscribed square (4 > 3.54).
    wrench = [-4, 0, -10, 0, 0, 0]
    assert can_resist(single_contact(wrench, friction="cone"))
    assert reference_solve(single_contact(wrench, friction="pyramid:4")).status == "infeasible"


def test_the_smoothed_cone_reference_is_the_networks_equilibrium():
    # a wide smoothing (1 % of the force scale) moves the optimum well away from the exact cone's;
    # the network's equilibrium equations (circuit.network, a separate implementation of g) are
    # the oracle: they vanish at the smoothed reference and not at the exact one
    problem = paper_example().with_friction(Cone(0.01))
    smoothed = reference_solve(problem, smoothed_cone=True)
    exact = reference_solve(problem)
    assert smoothed.status == exact.status == "optimal"
    scale = problem.force_scale
    assert np.linalg.norm(network_rhs(problem, smoothed.state)) <= 1e-9 * scale
    assert np.linalg.norm(network_rhs(problem, exact.state)) > 1e-4 * scale
    assert np.linalg.norm(smoothed.x - exact.x) > 1e-3 * np.linalg.norm(exact.x)
