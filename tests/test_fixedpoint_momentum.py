"""The core's momentum with restart (gfo.h, gfo_problem.momentum): the C core and the bit-true
model agree bit for bit after every step (real pyramid grasps with rails, random states over the
whole 32-bit range where the extrapolation saturates, tight rails that hold y^ and z^), the state
setters forget the momentum, runs to convergence agree, and the solver with momentum settles a
real grasp to the reference optimum in fewer steps than without.

Oracles: the plain core (momentum off) for a step without momentum; Clarabel for the optimum."""

from dataclasses import replace

import numpy as np
import pytest
from test_cli import compile_and_run
from test_fixedpoint_bitexact import assert_lockstep, paper_fixed_problem, random_raw_state

from circuit.acceleration import CONSTANT_X_FACTOR, MOMENTUM_STEPS, AcceleratedScheme
from circuit.errors import InputError
from circuit.grasps import real_grasp
from circuit.network import initial_state
from circuit.reference import reference_solve
from fixedpoint import core_facts
from fixedpoint.binding import COMPILED_FRAC_BITS, CCore
from fixedpoint.codegen import generate
from fixedpoint.constants import coefficient_sums, prepare_from_envelope
from fixedpoint.core import FixedPointSolver, deadband
from fixedpoint.envelope_units import CoreLimits
from fixedpoint.model import BitTrueModel

F = COMPILED_FRAC_BITS


def _real_pyramid(seed: int, m: int = 4):
    """A seeded real pyramid:20 grasp that the reference solves, with its momentum setup."""
    rng = np.random.default_rng(seed)
    while True:
        problem = real_grasp(rng, m, "pyramid:20", "sphere")
        ref = reference_solve(problem)
        if ref.success:
            setup, fixed = prepare_from_envelope(problem, F, "improved", momentum=True)
            return problem, ref, setup, fixed


def test_the_hold_equals_the_float_map():
    assert core_facts.MOMENTUM_STEPS == MOMENTUM_STEPS


def test_a_real_grasp_every_step_with_rails_and_restarts():
    _, _, setup, fixed = _real_pyramid(3)
    wrench = fixed.format.quantise(setup.problem.wrench)
    # x moves CONSTANT_X_FACTOR of the way to the minimiser: its own weight is 1 - CONSTANT_X_FACTOR
    own = (1 - CONSTANT_X_FACTOR) * fixed.format.one
    assert fixed.momentum and np.all(np.abs(fixed.weight_xx.diagonal() - own) <= 1)
    assert_lockstep(fixed, wrench, 700, limits=setup.limits)
    model = BitTrueModel(fixed, setup.limits)
    model.set_wrench(wrench)
    counters = []
    for _ in range(700):
        model.step()
        counters.append(int(model.since_restart[0]))
    assert max(counters) > 5 and 0 in counters[10:]  # momentum built up, and the test restarted it


@pytest.mark.parametrize("friction", ["paraboloid", "pyramid:20"])
def test_random_states_over_the_whole_range(friction):
    """Three steps from random states and wrenches anywhere in the range: the first step's
    momentum is 0, the next ones extrapolate from a state that jumped, saturating."""
    fixed, _, _ = paper_fixed_problem(friction)
    fixed = replace(fixed, momentum=True)
    rng = np.random.default_rng(20261215)
    for trial in range(30):
        state, wrench = random_raw_state(fixed, rng, trial)
        assert_lockstep(fixed, wrench, 3, state)


def test_tight_rails_hold_the_extrapolated_duals():
    _, _, setup, fixed = _real_pyramid(3)
    wrench = fixed.format.quantise(setup.problem.wrench)
    tight = CoreLimits(np.maximum(setup.limits.rail_y // 64, 1), np.maximum(setup.limits.rail_z // 64, 1))
    _, _ = assert_lockstep(fixed, wrench, 300, limits=tight)
    core = CCore(fixed, tight)
    core.set_wrench(wrench)
    assert core.run(300, 0).clamps > 0


def test_the_setters_forget_the_momentum():
    """After set_state, reset or set_wrench the next step is the plain map's step (beta = 0)."""
    _, _, setup, fixed = _real_pyramid(3)
    wrench = fixed.format.quantise(setup.problem.wrench)
    with_momentum, plain = CCore(fixed, setup.limits), CCore(replace(fixed, momentum=False), setup.limits)
    for core in (with_momentum, plain):
        core.set_wrench(wrench)
    with_momentum.run(50, 0)
    state = with_momentum.state
    with_momentum.run(3, 0)  # momentum built up again
    with_momentum.state = state
    plain.state = state
    with_momentum.run(1, 0)
    plain.run(1, 0)
    assert np.array_equal(with_momentum.state, plain.state)
    for forget in (lambda core: core.reset(), lambda core: core.set_wrench(wrench)):
        with_momentum.run(5, 0)
        plain.state = with_momentum.state
        forget(with_momentum)
        forget(plain)
        plain.state = with_momentum.state  # reset zeroes both; set_wrench keeps the state
        with_momentum.run(1, 0)
        plain.run(1, 0)
        assert np.array_equal(with_momentum.state, plain.state)


def test_runs_to_convergence_agree_with_the_batch_model():
    grasps = [_real_pyramid(seed) for seed in (3, 4)]
    for _, _, setup, fixed in grasps:
        wrench = fixed.format.quantise(setup.problem.wrench)
        tolerance = deadband(fixed)
        core, model = CCore(fixed, setup.limits), BitTrueModel(fixed, setup.limits)
        core.set_wrench(wrench)
        model.set_wrench(wrench)
        info, batch = core.run(20_000, tolerance), model.run(20_000, tolerance)
        assert info.status == "converged" and batch.status[0] == core_facts.CONVERGED
        assert (info.steps, info.saturations, info.last_residual, info.clamps) == (
            batch.steps[0],
            batch.saturations[0],
            batch.last_residual[0],
            batch.clamps[0],
        )
        assert np.array_equal(core.state, model.state[0])


def test_the_solver_with_momentum_settles_a_real_grasp_in_fewer_steps():
    problem, ref, _, _ = _real_pyramid(3)
    fast = FixedPointSolver(problem, network="improved", momentum=True).solve()
    plain = FixedPointSolver(problem, network="improved").solve()
    assert fast.success and plain.success
    assert fast.steps < plain.steps
    assert np.linalg.norm(np.ravel(fast.forces) - ref.x) <= 1e-4 * np.linalg.norm(ref.x)


def test_the_extrapolation_is_in_the_range_check():
    _, _, _, fixed = _real_pyramid(3)
    sums = coefficient_sums(fixed)
    assert sums.size == coefficient_sums(replace(fixed, momentum=False)).size + 1
    assert sums[-1] == 3 << F


def test_momentum_needs_an_envelope_network_and_the_pyramid():
    problem, _, _, _ = _real_pyramid(3)
    with pytest.raises(InputError, match="momentum"):
        FixedPointSolver(problem, momentum=True)
    with pytest.raises(TypeError, match="momentum"):
        FixedPointSolver(problem, network="improved", momentum="yes")
    rng = np.random.default_rng(5)
    with pytest.raises(InputError, match="friction.*paraboloid"):
        FixedPointSolver(real_grasp(rng, 4, "paraboloid", "box"), network="improved", momentum=True)


def test_generated_code_with_momentum_compiles_runs_and_matches_the_core(tmp_path):
    problem, ref, _, _ = _real_pyramid(3)
    code = generate(problem, F, network="improved", momentum=True)
    header = code.files["grasp_problem.h"]
    assert "    .momentum = 1,\n" in header and "#define GRASP_MOMENTUM 1" in header
    assert ".momentum" not in generate(problem, F, network="improved").files["grasp_problem.h"]
    for name, text in code.files.items():
        (tmp_path / name).write_text(text)
    status, stdout, x = compile_and_run(tmp_path, F)
    assert status == 0 and stdout.startswith("converged"), stdout
    solver = FixedPointSolver(problem, network="improved", momentum=True)
    result = solver.solve()
    assert f"after {result.steps} steps" in stdout  # the same core, the same run
    assert np.linalg.norm(x - ref.x) <= 1e-4 * np.linalg.norm(ref.x)


def test_the_core_runs_the_float_constant_step_map_to_rounding():
    """Step by step from the cold start, the bit-true model with momentum follows the float
    constant-step momentum map (circuit.acceleration) of the same scaled problem and steps, to the
    accumulated rounding of the format."""
    _, _, setup, fixed = _real_pyramid(3)
    eq = setup.problem
    scheme = AcceleratedScheme(setup.scheme.step_x, (setup.scheme.step_y, setup.scheme.step_z))
    u = initial_state(eq)
    advance = scheme.stepper(eq, u)
    model = BitTrueModel(fixed, setup.limits)
    model.set_wrench(fixed.format.quantise(eq.wrench))
    lsb = 2.0**-F
    for k in range(150):
        u = advance(u)
        model.step()
        gap = np.abs(model.state[0] * lsb - u).max()
        assert gap <= 1e-4 * max(1.0, np.abs(u).max()), f"step {k + 1}: {gap:.3g}"
    assert np.abs(u).max() > 1000 * lsb  # it has moved far from the cold start


# Seeds of 30-contact pyramid:20 sphere grasps on which the quiet-step rule was needed, each
# measured on another machine: seed 5 oscillated without the rule where it was found and
# converges without it on an AMD EPYC, where seed 1 oscillates. The integer map is bit-exact, so
# the difference is in the float setup's last bits (a machine-dependent rounding, not traced).
QUIET_RULE_SEEDS = (5, 1)


def _seeded_momentum_grasp(seed):
    rng = np.random.default_rng(seed)
    while True:
        problem = real_grasp(rng, 30, "pyramid:20", "sphere")
        try:
            solver = FixedPointSolver(problem, network="improved", momentum=True)
        except ValueError:  # no design for this grasp's envelope: the next one
            continue
        ref = reference_solve(problem)
        if ref.success:
            return problem, solver, ref


def test_a_quiet_step_restarts_the_momentum(monkeypatch):
    # with beta near 1 the integer map can end in an oscillation of tens of LSBs that the restart
    # test never catches; a step in which no dual moves by more than MOMENTUM_QUIET LSBs restarts
    # it. With the rule the core converges on every grasp of QUIET_RULE_SEEDS; without it, it
    # oscillates to MAX_STEPS on at least one of them (on this machine or another)
    stuck_without_rule = []
    for seed in QUIET_RULE_SEEDS:
        problem, solver, ref = _seeded_momentum_grasp(seed)
        result = solver.solve(20_000)
        assert result.status == "converged", f"seed {seed}: {result.message}"
        assert np.linalg.norm(result.forces.ravel() - ref.x) <= 1e-4 * np.linalg.norm(ref.x)
        model = BitTrueModel(solver.fixed, solver.setup.limits)
        model.set_wrench(solver.format.quantise(solver.setup.scaling.wrench(problem.wrench), "wrench"))
        with monkeypatch.context() as patch:
            patch.setattr("fixedpoint.model.MOMENTUM_QUIET", -1)  # the rule off
            info = model.run(20_000, solver.tolerance)
        stuck_without_rule.append(
            info.status[0] == core_facts.MAX_STEPS and info.last_residual[0] > 8 * solver.tolerance
        )
    assert any(stuck_without_rule)
