"""The C core's forces against independent answers: the reference optimum (circuit.reference,
Clarabel plus Newton refinement: total error) and the float64 discrete map on the same scaled
problem (quantisation error alone); saturation reported; warm starts; errors from the core as
exceptions. The error budget (docs/fixedpoint.md): relative force error <= 1e-6 on the paper's example and <= 1e-5
on generated grasps with m <= 10, for the paraboloid and pyramid:20, in the default format."""

import functools
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import examples, relative_error

from circuit.discrete import run_discrete
from circuit.errors import InputError, InputTypeError
from circuit.problem import paper_example, paper_wrench
from circuit.reference import reference_solve
from circuit.testing import resistible_grasps
from fixedpoint.binding import COMPILED_FRAC_BITS, MAX_CONTACTS, CCore, CoreError
from fixedpoint.core import FixedPointSolver
from fixedpoint.model import BitTrueModel
from fixedpoint.qformat import FormatError

PAPER_TARGET = 1e-6
GENERATED_TARGET = 1e-5
MODELS = ["paraboloid", "pyramid:20"]


@functools.cache
def paper_solver(friction):
    problem = paper_example(friction)
    return FixedPointSolver(problem, u_star=reference_solve(problem).state)


@pytest.mark.parametrize("friction", MODELS)
def test_paper_example_against_reference(friction):
    solver = paper_solver(friction)
    result = solver.solve()
    assert result.status == "converged", result.message
    assert result.saturations == 0
    assert result.format == f"Q{31 - COMPILED_FRAC_BITS}.{COMPILED_FRAC_BITS}"
    assert relative_error(result.forces, reference_solve(solver.problem).x) <= PAPER_TARGET


@pytest.mark.parametrize("friction", MODELS)
def test_paper_example_against_float_map(friction):
    """Quantisation alone: the float64 run of the same map on the same scaled problem."""
    solver = paper_solver(friction)
    result = solver.solve()
    float_run = run_discrete(solver.setup.problem, solver.setup.scheme, tol=1e-13, max_steps=50_000)
    assert float_run.success
    x_float = solver.setup.scaling.forces(float_run.u[: 3 * solver.problem.m])
    assert relative_error(result.forces, x_float) <= PAPER_TARGET


@settings(max_examples=examples(6))
@given(resistible_grasps(3, 10, frictions=st.sampled_from(MODELS)))
def test_generated_grasps_against_reference(problem):
    reference = reference_solve(problem)
    solver = FixedPointSolver(problem, u_star=reference.state)
    result = solver.solve()
    assert result.status == "converged", result.message
    assert result.saturations == 0
    assert relative_error(result.forces, reference.x) <= GENERATED_TARGET


@pytest.mark.parametrize("friction", MODELS)
def test_oversized_wrench_saturates_and_says_so(friction):
    solver = paper_solver(friction)
    solver.set_wrench(12 * solver.problem.wrench)  # in range itself, but not the transient it drives
    result = solver.solve(2000)
    assert result.status == "saturated" and not result.success
    assert result.saturations > 0
    assert "saturated" in result.message
    with pytest.raises(FormatError, match="wrench.*beyond the range.*fits Q"):
        solver.set_wrench(1e4 * solver.problem.wrench)  # not even representable
    solver.set_wrench(solver.problem.wrench)
    assert solver.solve().saturations == 0  # and the solver is usable again


@pytest.mark.parametrize("friction", MODELS)
def test_warm_start_follows_the_moving_load(friction):
    """The paper's moving load, 20 steps per tick from the previous state, is followed better than
    20 steps from a cold start give, and a warm run to convergence meets the paper target."""
    solver = paper_solver(friction)
    solver.solve()
    for theta in np.linspace(0, 2 * np.pi, 13)[1:]:
        wrench = paper_wrench(theta)
        x_ref = reference_solve(solver.problem.with_wrench(wrench)).x
        solver.set_wrench(wrench)
        warm = solver.run(20)
        assert warm.saturations == 0
        warm_state = solver.core.state
        cold = solver.solve(20)
        assert relative_error(warm.forces, x_ref) < relative_error(cold.forces, x_ref)
        solver.core.state = warm_state
    result = solver.run()
    assert result.status == "converged"
    assert relative_error(result.forces, x_ref) <= PAPER_TARGET


@pytest.mark.parametrize("friction", MODELS)
def test_multipliers_never_negative(friction):
    """Theorem 1 holds exactly in fixed point: y >= 0 after every step."""
    fixed = paper_solver(friction).fixed
    model = BitTrueModel(fixed)
    model.set_wrench(fixed.format.quantise(paper_solver(friction).setup.problem.wrench))
    for _ in range(300):
        model.step()
        assert np.all(model.y >= 0)


def test_core_errors_become_exceptions():
    fixed = paper_solver("paraboloid").fixed
    with pytest.raises(CoreError, match=r"gfo_init: every step must be > 0.*gfo_error -5") as err:
        CCore(replace(fixed, step_z=np.zeros(6, np.int64)))
    assert err.value.code == -5
    big = MAX_CONTACTS + 1
    with pytest.raises(CoreError, match="number of contacts") as err:
        CCore(
            replace(
                fixed,
                Q=np.eye(3 * big, dtype=np.int64),
                q=np.zeros(3 * big, np.int64),
                G=np.zeros((6, 3 * big), np.int64),
                mu=np.ones(big, np.int64),
                step_x=np.ones(3 * big, np.int64),
                step_y=np.ones(big, np.int64),
            )
        )
    assert err.value.code == -2
    core = CCore(fixed)
    with pytest.raises(CoreError, match="max_steps must be at least 1"):
        core.run(0)
    with pytest.raises(CoreError, match="tolerance must be >= 0"):
        core.run(1, -1)


def test_a_bad_raw_state_is_refused_by_name_by_the_core_and_the_bit_true_model():
    fixed = FixedPointSolver(paper_example(friction="pyramid:8")).fixed
    good = np.zeros(fixed.state_size, np.int64)
    negative_y, lowest = good.copy(), good.copy()
    negative_y[3 * fixed.m] = -1
    lowest[0] = -(2**31)  # no positive twin: the core's saturation keeps to +-Q_MAX
    refusals = [
        (negative_y, InputError, "multipliers y must be >= 0"),
        (good[:-1], InputError, "expected 39 values"),
        (lowest, InputError, "within"),
        (good + 0.5, InputTypeError, "a fraction would be dropped"),
        (good + 1j, InputTypeError, "complex"),
        ("state", InputTypeError, "raw integer values"),
    ]
    for target in (CCore(fixed), BitTrueModel(fixed)):
        for value, error, message in refusals:
            with pytest.raises(error, match=message) as refused:
                target.state = value
            assert refused.value.field == "state"
        target.state = good.astype(float)  # integral floats are raw values


def test_other_formats_are_refused_by_the_compiled_core():
    problem = paper_example()
    with pytest.raises(FormatError, match=f"compiled core uses {COMPILED_FRAC_BITS}.*BitTrueModel"):
        FixedPointSolver(problem, frac_bits=COMPILED_FRAC_BITS - 4, u_star=reference_solve(problem).state)
