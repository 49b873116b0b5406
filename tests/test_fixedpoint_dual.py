"""The core's dual map (GFO_PYRAMID_DUAL, gfo.h "The dual map"): the C core and the bit-true model
agree bit for bit after every step (real pyramid:20 grasps of 3 to 16 contacts, with and without
momentum, with the setup's rails and envelope; random raw states and wrenches over the whole 32-bit
range; tight rails), the integer projection is the float one (circuit.dual_network.project_pyramid)
within a few LSBs, the envelope's bounds hold at the reference optimum, and the solver set up from
the envelope alone settles real grasps to the reference optimum, cold and warm.

Oracles: circuit.dual_network.project_pyramid (the float projection) and Clarabel
(circuit.reference.reference_solve) for the optimum and its multipliers."""

from dataclasses import replace

import numpy as np
import pytest
from test_cli import compile_and_run
from test_fixedpoint_bitexact import assert_lockstep

from circuit.dual_network import project_pyramid
from circuit.errors import InputError
from circuit.grasps import real_grasp
from circuit.problem import GraspProblem, ProblemError, paper_example
from circuit.reference import reference_solve
from fixedpoint.binding import COMPILED_FRAC_BITS, CCore, CoreError
from fixedpoint.codegen import generate
from fixedpoint.core import FixedPointSolver
from fixedpoint.dual_model import DualBitTrueModel, check_dual_range
from fixedpoint.dual_setup import design_dual
from fixedpoint.envelope_units import NO_LIMITS, CoreLimits
from fixedpoint.qformat import Q_MAX, FormatError

F = COMPILED_FRAC_BITS


def _real(seed: int, m: int):
    """A seeded real pyramid:20 grasp that the reference solves and whose envelope the dual setup
    holds (a grasp that cannot squeeze its object has no envelope bounds), with its solution."""
    rng = np.random.default_rng(seed)
    while True:
        problem = real_grasp(rng, m, "pyramid:20", ["sphere", "box", "cylinder"][seed % 3])
        ref = reference_solve(problem)
        try:
            design_dual(problem, F)
        except ProblemError:
            continue
        if ref.success:
            return problem, ref


@pytest.mark.parametrize("m", [3, 4, 8, 16])
@pytest.mark.parametrize("momentum", [False, True])
def test_real_grasps_every_step(m, momentum):
    problem, _ = _real(100 + m, m)
    setup = design_dual(problem, F, momentum)
    wrench = setup.fixed.format.quantise(setup.scaling.wrench(problem.wrench))
    core, saturations = assert_lockstep(setup.fixed, wrench, 300, limits=setup.limits)
    assert saturations == 0 and np.any(core.forces != 0)


@pytest.mark.parametrize("momentum", [False, True])
def test_random_states_over_the_whole_range(momentum):
    """Steps from random raw states and wrenches anywhere in the 32-bit range (every narrowing
    saturates somewhere), without rails and with rails a few LSBs to the whole range wide."""
    problem, _ = _real(7, 4)
    fixed = design_dual(problem, F, momentum).fixed
    rng = np.random.default_rng(20261221)
    for trial in range(30):
        magnitude = [Q_MAX, 2**26, 2**12][trial % 3]
        state = rng.integers(-magnitude, magnitude, size=fixed.state_size, endpoint=True)
        wrench = rng.integers(-magnitude, magnitude, size=6, endpoint=True)
        rail = rng.integers(1, Q_MAX, size=6, endpoint=True) if trial % 2 else None
        limits = NO_LIMITS if rail is None else CoreLimits(np.zeros(0, np.int64), rail)
        if rail is not None:
            state[-6:] = np.clip(state[-6:], -rail, rail)
        assert_lockstep(fixed, wrench, 3, state, limits)


def test_the_integer_projection_is_the_float_one():
    """x from one step at random z equals the float projection of the core's own v = G~'z (rounded
    weights, exact arithmetic) within 8 (1 + |v|) LSBs, for every branch of the rule: each rounding
    costs at most half an LSB, and each quantised constant (mu, c, the gains, the cosines and
    sines: half an LSB each) times a signal of size |v| at most |v| / 2 LSBs, a handful of each
    along the longest branch."""
    problem, _ = _real(11, 6)
    fixed = design_dual(problem, F).fixed
    model = DualBitTrueModel(fixed)
    rng = np.random.default_rng(5)
    z = rng.integers(-(2**28), 2**28, size=(400, 6))
    facets = fixed.facets
    mu = fixed.format.to_real(fixed.edge_mu)
    branches: set[str] = set()
    for row in z:
        model.state = np.r_[np.zeros(3 * fixed.m, np.int64), row]
        model.step()
        v = (fixed.weight.T.astype(float) @ row) / fixed.format.one  # raw v before its rounding
        real_v = v / fixed.format.one
        expected = project_pyramid(real_v.reshape(fixed.m, 3), mu, facets).ravel()
        bound = 8 * (1 + np.abs(real_v).max()) * fixed.format.lsb
        assert np.abs(model.x[0] * fixed.format.lsb - expected).max() <= bound
        branches.update(_branches(real_v.reshape(fixed.m, 3), model.x[0].reshape(fixed.m, 3)))
    assert branches == {"inside", "facet", "edge", "origin"}


def _branches(v, x) -> set[str]:
    """Which branch gave each contact's raw x from its real v: v itself, the origin, or on the
    boundary, an edge when its two largest facet values cos_j x1 + sin_j x2 agree (within 1e-5 |x|),
    else a facet's plane."""
    out = set()
    a = 2 * np.pi * np.arange(20) / 20
    for vi, xi in zip(v, x):
        if np.all(xi == 0):
            out.add("origin")
        elif np.allclose(vi * 2.0**F, xi, atol=1):
            out.add("inside")
        else:
            second, first = np.sort(np.cos(a) * xi[0] + np.sin(a) * xi[1])[-2:]
            out.add("edge" if first - second <= 1e-5 * np.linalg.norm(xi) else "facet")
    return out


def test_the_envelope_bounds_hold_at_the_optimum():
    """sum_ij y*_ij <= Y, |x*| <= F* and |G'z*| = |z~*| <= Z (fixedpoint.dual_setup) at the
    reference optimum (Q = I, q = 0), on real grasps of 3 to 16 contacts."""
    for m in (3, 6, 12, 16):
        problem, ref = _real(200 + m, m)
        bounds = design_dual(problem, F).bounds
        assert np.linalg.norm(ref.x) <= bounds.force
        assert np.sum(ref.y) <= bounds.multipliers
        assert np.linalg.norm(problem.G.T @ ref.z) <= bounds.z


@pytest.mark.parametrize("momentum", [False, True])
def test_the_solver_settles_real_grasps(momentum):
    """Cold starts to the core's convergence test. The plain map's rate follows the dual's
    conditioning: on the m = 3 grasp of seed 303 the float map too needs more than 100,000 steps
    (its gradient test passes after 54,584 integer steps with the forces 2e-3 off), so the plain
    map runs on the others."""
    for m in (3, 4, 8, 16) if momentum else (4, 8, 16):
        problem, ref = _real(300 + m, m)
        solver = FixedPointSolver(problem, network="dual", momentum=momentum)
        result = solver.solve(20_000)
        assert result.status == "converged" and result.saturations == 0, (m, result.message)
        assert np.linalg.norm(result.forces.ravel() - ref.x) <= 1e-3 * np.linalg.norm(ref.x), m


def test_a_warm_start_after_a_new_load():
    """The control loop: a new load set with gfo_set_wrench, the state kept; the core settles to
    that load's reference optimum in fewer steps than from the cold start."""
    problem, _ = _real(17, 4)
    solver = FixedPointSolver(problem, network="dual", momentum=True)
    assert solver.solve(20_000).success
    turned = (
        problem.wrench * np.r_[1.0, 1.0, 0.9, 1.0, 1.0, 1.0]
        + np.r_[0.05, -0.05, 0, 0, 0, 0] * np.abs(problem.wrench).max()
    )
    moved = GraspProblem(problem.contacts, turned, problem.friction, problem.Q, problem.q)
    ref = reference_solve(moved)
    assert ref.success
    solver.set_wrench(turned)
    warm = solver.run(20_000)
    cold = solver.solve(20_000)
    assert warm.success and cold.success and warm.steps < cold.steps
    assert np.linalg.norm(warm.forces.ravel() - ref.x) <= 1e-3 * np.linalg.norm(ref.x)


def test_an_outside_load_is_reported_and_held():
    problem, _ = _real(19, 4)
    solver = FixedPointSolver(problem, network="dual", momentum=True)
    solver.set_wrench(problem.wrench * 10 * problem.design_envelope.max_force / np.linalg.norm(problem.wrench[:3]))
    assert solver.run(2000).status == "outside_envelope"
    solver.set_wrench(problem.wrench)
    assert solver.run(20_000).success


def test_refusals_name_the_field():
    with pytest.raises(ProblemError, match="friction"):
        design_dual(paper_example("cone"), F)
    problem, _ = _real(23, 4)
    weighted = GraspProblem(problem.contacts, problem.wrench, problem.friction, np.diag(np.arange(12) + 1.0))
    with pytest.raises(ProblemError, match="Q"):
        design_dual(weighted, F)
    fixed = design_dual(problem, F).fixed
    for field, value in (("edge_gain", 0), ("facet_gain", fixed.format.one + 1), ("mu", -1)):
        bad = replace(fixed, **{field: np.full(fixed.m, value, np.int64)})
        with pytest.raises(FormatError, match=field):
            check_dual_range(bad)
        with pytest.raises(CoreError, match="-14"):
            CCore(bad)
    # a z row's 1 + |G~ row|_1 + |L^-1 row|_1 is 6.8 on this m = 16 grasp: beyond Q2.29's 4, within Q3.28's 8
    with pytest.raises(FormatError, match=r"whiten \(a z row\).*Q3\.28 \(frac_bits <= 28\) would fit"):
        design_dual(_real(316, 16)[0], 29)
    assert design_dual(_real(316, 16)[0], 28).fixed.frac_bits == 28
    huge = replace(fixed, whiten=np.full((6, 6), Q_MAX // 4, np.int64))
    with pytest.raises(FormatError, match="whiten"):
        check_dual_range(huge)
    with pytest.raises(CoreError, match="-6"):
        CCore(huge)


def test_a_batch_equals_separate_cores():
    problem, _ = _real(29, 4)
    setup = design_dual(problem, F, True)
    fixed = setup.fixed
    loads = [fixed.format.quantise(setup.scaling.wrench(problem.wrench * s)) for s in (0.5, 1.0, 2.0)]
    model = DualBitTrueModel([fixed] * 3, setup.limits)
    model.set_wrench(np.array(loads))
    info = model.run(5000, 1)
    for i, load in enumerate(loads):
        core = CCore(fixed, setup.limits)
        core.set_wrench(load)
        one = core.run(5000, 1)
        assert np.array_equal(core.state, model.state[i])
        assert (one.steps, one.last_residual) == (info.steps[i], info.last_residual[i])


def test_a_batch_needs_dual_problems_of_one_shape():
    fixed = design_dual(_real(31, 3)[0], F).fixed
    other = design_dual(_real(37, 4)[0], F).fixed
    with pytest.raises(InputError, match="DualFixedProblem"):
        DualBitTrueModel([fixed, object()])
    with pytest.raises(InputError, match=r"problems\[1\]"):
        DualBitTrueModel([fixed, other])


def test_generated_code_compiles_runs_and_matches_the_core(tmp_path):
    """fixedpoint.codegen.generate(network='dual'): the header holds the dual map's problem, the
    example compiles with the core, converges in the steps FixedPointSolver takes, and prints
    forces within 1e-4 of Clarabel's optimum."""
    problem, ref = _real(41, 4)
    code = generate(problem, F, network="dual", momentum=True)
    header = code.files["grasp_problem.h"]
    assert ".model = GFO_PYRAMID_DUAL" in header and ".whiten = grasp_whiten" in header
    assert ".rail_y" not in header and ".rail_z = grasp_rail_z" in header and "#define GRASP_STATE 18" in header
    for name, text in code.files.items():
        (tmp_path / name).write_text(text)
    status, stdout, x = compile_and_run(tmp_path, F)
    assert status == 0 and stdout.startswith("converged"), stdout
    result = FixedPointSolver(problem, network="dual", momentum=True).solve()
    assert f"after {result.steps} steps" in stdout
    assert np.linalg.norm(x - ref.x) <= 1e-4 * np.linalg.norm(ref.x)
