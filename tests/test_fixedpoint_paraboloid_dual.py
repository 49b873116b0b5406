"""The core's paraboloid dual map (GFO_PARABOLOID_DUAL, gfo.h "The paraboloid's dual map"): the C
core and the bit-true model agree bit for bit after every step (real paraboloid grasps with and
without momentum, with the setup's rails and envelope; random raw states over the whole 32-bit
range), the integer projection is the float one (circuit.dual_network.project_paraboloid) within a
stated number of LSBs at random points of the whole range, the envelope's bounds hold at the
reference optimum, and the solver set up from the envelope alone settles real grasps near the
reference optimum.

Oracles: circuit.dual_network.project_paraboloid (the float projection, Newton's method in float)
and Clarabel (circuit.reference.reference_solve) for the optimum and its multipliers."""

from dataclasses import replace

import numpy as np
import pytest
from test_cli import compile_and_run
from test_fixedpoint_bitexact import assert_lockstep

from circuit.dual_network import project_paraboloid
from circuit.grasps import real_grasp
from circuit.problem import ProblemError
from circuit.reference import ReferenceSolverError, reference_solve
from fixedpoint.binding import COMPILED_FRAC_BITS, CCore, CoreError
from fixedpoint.codegen import generate
from fixedpoint.core import FixedPointSolver
from fixedpoint.dual_model import MIN_MU_LSBS, check_dual_range, check_paraboloid_resolution, paraboloid_projection
from fixedpoint.dual_setup import design_dual
from fixedpoint.envelope_units import NO_LIMITS, CoreLimits
from fixedpoint.qformat import Q_MAX, FormatError

F = COMPILED_FRAC_BITS


def _real(m: int, seed: int = 0):
    """The first real paraboloid grasp of m contacts from seed 500 + 10 m + seed on whose envelope
    the dual setup holds (most real paraboloid grasps' envelopes are not shown to be held, or give
    a force unit too coarse for mu: both refused) and that the reference solves, with its solution."""
    while True:
        rng = np.random.default_rng(500 + 10 * m + seed)
        problem = real_grasp(rng, m, "paraboloid", ["sphere", "box", "cylinder"][seed % 3])
        seed += 1
        try:
            design_dual(problem, F)
            ref = reference_solve(problem)
        except (ProblemError, FormatError, ReferenceSolverError):
            continue
        if ref.success:
            return problem, ref


@pytest.mark.parametrize("m", [4, 8, 12])
@pytest.mark.parametrize("momentum", [False, True])
def test_real_grasps_every_step(m, momentum):
    problem, _ = _real(m)
    setup = design_dual(problem, F, momentum)
    assert setup.fixed.model == 4 and setup.fixed.facets == 0
    wrench = setup.fixed.format.quantise(setup.scaling.wrench(problem.wrench))
    core, saturations = assert_lockstep(setup.fixed, wrench, 200, limits=setup.limits)
    assert saturations == 0 and np.any(core.forces != 0)


@pytest.mark.parametrize("momentum", [False, True])
def test_random_states_over_the_whole_range(momentum):
    """Steps from random raw states and wrenches anywhere in the 32-bit range, mu from 1 LSB to the
    range, without rails and with rails a few LSBs to the whole range wide."""
    fixed = design_dual(_real(4)[0], F, momentum).fixed
    rng = np.random.default_rng(20261222)
    for trial in range(30):
        magnitude = [Q_MAX, 2**26, 2**12][trial % 3]
        mu = rng.integers(1, [Q_MAX, 2**20, 2**4][(trial // 3) % 3], size=fixed.m, endpoint=True)
        state = rng.integers(-magnitude, magnitude, size=fixed.state_size, endpoint=True)
        wrench = rng.integers(-magnitude, magnitude, size=6, endpoint=True)
        rail = rng.integers(1, Q_MAX, size=6, endpoint=True) if trial % 2 else None
        limits = NO_LIMITS if rail is None else CoreLimits(np.zeros(0, np.int64), rail)
        if rail is not None:
            state[-6:] = np.clip(state[-6:], -rail, rail)
        assert_lockstep(replace(fixed, mu=mu), wrench, 3, state, limits)


def test_the_integer_projection_is_the_float_one():
    """At 200,000 random raw points (|v| from 2^-5 to 2^7 in Q7.24, clipped to the range, mu from
    2^-4 to 2^2 as forces) the integer x is the float nearest point within 2 + |x| 2^-26 LSBs per
    component, where its n is not clipped: the gain g is found to about 2^-29 of itself, so
    t = [g w] is off by half an LSB plus |t| 2^-28 and n = [R g^2] by half an LSB plus 2 n 2^-28,
    with R's floor and the cubic's rounded g^3 adding a little of each; the test of inside is exact."""
    rng = np.random.default_rng(7)
    count = 200_000
    v = rng.normal(size=(count, 3)) * 2.0 ** rng.uniform(-5, 7, size=(count, 1))
    raw = np.clip(np.round(v * 2**F), -Q_MAX, Q_MAX).astype(np.int64)
    mu = np.clip(np.round(2.0 ** rng.uniform(-4, 2, size=count) * 2**F), 1, Q_MAX).astype(np.int64)
    x, clipped = paraboloid_projection(raw, mu)
    expected = project_paraboloid(raw.astype(float), mu.astype(float))  # in LSBs: mu scales as a force
    inside = raw[:, 0] ** 2 + raw[:, 1] ** 2 <= mu * raw[:, 2]
    assert np.array_equal(x[inside], raw[inside]) and 0.05 < inside.mean() < 0.5
    kept = ~clipped
    bound = 2 + np.abs(expected[kept]) * 2.0**-26
    assert np.all(np.abs(x[kept] - expected[kept]) <= bound)
    assert np.all(x[clipped, 2] == Q_MAX) and np.all(expected[clipped, 2] > Q_MAX - 2)


def test_the_envelope_bounds_hold_at_the_optimum():
    """y_i* <= Y (the largest per-contact bound), |x*| <= F* and |G'z*| = |z~*| <= Z
    (fixedpoint.dual_setup) at the reference optimum (Q = I, q = 0)."""
    for m in (4, 8, 12):
        problem, ref = _real(m)
        bounds = design_dual(problem, F).bounds
        assert np.linalg.norm(ref.x) <= bounds.force
        assert np.max(ref.y) <= bounds.multipliers
        assert np.linalg.norm(problem.G.T @ ref.z) <= bounds.z


@pytest.mark.parametrize("momentum", [False, True])
def test_the_solver_settles_real_grasps(momentum):
    """Cold starts to the core's convergence test, the forces within 2 / mu_raw + 1e-4 of the
    reference (relative): the envelope's loose bound on |z| (hundreds to thousands of times |z~*|
    on these grasps) makes the force unit coarse, and the rounding of mu_i / unit, 1 / (2 mu_raw)
    relative, then moves each friction limit (measured: 6.8e-6 .. 4.2e-3 off for mu_raw from
    249,615 down to 25 LSBs on 46 real grasps)."""
    for m in (4, 6, 8, 12):
        problem, ref = _real(m)
        solver = FixedPointSolver(problem, network="dual", momentum=momentum)
        result = solver.solve(20_000)
        assert result.status == "converged" and result.saturations == 0, (m, result.message)
        error = np.linalg.norm(result.forces.ravel() - ref.x) / np.linalg.norm(ref.x)
        assert error <= 2 / solver.fixed.mu.min() + 1e-4, (m, error)


def test_refusals_name_the_field():
    problem, _ = _real(4)
    fixed = design_dual(problem, F).fixed
    bad = replace(fixed, mu=np.zeros(fixed.m, np.int64))
    with pytest.raises(FormatError, match="mu"):
        check_dual_range(bad)
    with pytest.raises(CoreError, match="-14"):
        CCore(bad)
    coarse = replace(fixed, mu=np.full(fixed.m, MIN_MU_LSBS - 1, np.int64))
    with pytest.raises(FormatError, match=r"mu: the paraboloid's mu_i / force unit is 63 LSBs"):
        check_paraboloid_resolution(coarse)


def test_generated_code_compiles_runs_and_matches_the_core(tmp_path):
    """fixedpoint.codegen.generate(network='dual') for the paraboloid: the header holds the
    paraboloid's dual map (no pyramid arrays), the example compiles with the core, converges in the
    steps FixedPointSolver takes and prints the forces FixedPointSolver gives."""
    problem, _ = _real(4)
    code = generate(problem, F, network="dual", momentum=True)
    header = code.files["grasp_problem.h"]
    assert ".model = GFO_PARABOLOID_DUAL" in header and ".facets = 0" in header and ".edge_cos" not in header
    for name, text in code.files.items():
        (tmp_path / name).write_text(text)
    status, stdout, x = compile_and_run(tmp_path, F)
    assert status == 0 and stdout.startswith("converged"), stdout
    result = FixedPointSolver(problem, network="dual", momentum=True).solve()
    assert f"after {result.steps} steps" in stdout
    np.testing.assert_allclose(x, result.forces.ravel(), rtol=0, atol=1e-5 * np.abs(result.forces).max())
