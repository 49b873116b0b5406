"""The C core (through the binding) and the bit-true numpy model agree bit for bit after every step:
on the paper's example, on generated grasps, and on edge values (zero and saturating wrenches,
tiny and huge mu, random states over the whole 32-bit range, where every saturation path runs)."""

import functools
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import examples

from circuit.problem import paper_example, paper_wrench
from circuit.testing import resistible_grasps
from fixedpoint.binding import COMPILED_FRAC_BITS, CCore
from fixedpoint.constants import prepare
from fixedpoint.core import deadband
from fixedpoint.dual_model import DualBitTrueModel, DualFixedProblem
from fixedpoint.envelope_units import NO_LIMITS
from fixedpoint.model import BitTrueModel
from fixedpoint.qformat import Q_MAX

F = COMPILED_FRAC_BITS


def fixed_problem(problem):
    """The core's constants, the scaled wrench and the scaling of a physical problem."""
    setup, fixed = prepare(problem, F)
    return fixed, fixed.format.quantise(setup.problem.wrench), setup


@functools.cache
def paper_fixed_problem(friction):
    return fixed_problem(paper_example(friction))


@pytest.fixture(params=["paraboloid", "pyramid:20"])
def paper_fixed(request):
    return paper_fixed_problem(request.param)


def assert_lockstep(fixed, wrench, steps, state=None, limits=NO_LIMITS):
    """Step the core and the model side by side; compare state, saturations, clamps and residual.
    The model is the bit-true model of the constants' map (the dual maps' for DualFixedProblem)."""
    bit_true = DualBitTrueModel if isinstance(fixed, DualFixedProblem) else BitTrueModel
    core, model = CCore(fixed, limits), bit_true(fixed, limits)
    core.set_wrench(wrench)
    model.set_wrench(wrench)
    if state is not None:
        core.state = state
        model.state = state
    total_saturations = 0
    for k in range(steps):
        info = core.run(1, 0)
        clips, clamps, largest = model.step()
        assert np.array_equal(core.state, model.state[0]), f"states differ after step {k + 1}"
        assert info.saturations == clips[0], f"saturation counts differ at step {k + 1}"
        assert info.clamps == clamps[0], f"clamp counts differ at step {k + 1}"
        assert info.last_residual == largest[0], f"residuals differ at step {k + 1}"
        total_saturations += info.saturations
    return core, total_saturations


def test_paper_example_every_step(paper_fixed):
    fixed, wrench, _ = paper_fixed
    core, saturations = assert_lockstep(fixed, wrench, 400)
    assert saturations == 0
    assert np.any(core.state != 0)


def test_zero_wrench_stays_at_zero(paper_fixed):
    fixed, _, _ = paper_fixed
    core, saturations = assert_lockstep(fixed, np.zeros(6, np.int64), 20)
    assert saturations == 0
    assert np.all(core.state == 0)  # zero is the exact optimum and an exact fixed point


def test_saturating_wrench(paper_fixed):
    fixed, wrench, _ = paper_fixed
    huge = np.clip(wrench * 40, -Q_MAX, Q_MAX)
    _, saturations = assert_lockstep(fixed, huge, 60)
    assert saturations > 0


@pytest.mark.parametrize("mu_raw", [1, 2**30])
def test_tiny_and_huge_mu_paraboloid(mu_raw):
    """mu of one LSB, and the largest paraboloid mu the overflow check admits (2^30 raw)."""
    fixed, wrench, _ = paper_fixed_problem("paraboloid")
    fixed = replace(fixed, mu=np.full(fixed.m, mu_raw, np.int64))
    assert_lockstep(fixed, wrench, 150)


@pytest.mark.parametrize("scale", [1e-6, 3.0])
def test_tiny_and_huge_mu_pyramid(scale):
    fixed, wrench, _ = paper_fixed_problem("pyramid:20")
    fixed = replace(fixed, mu=np.maximum(1, np.floor(fixed.mu * scale)).astype(np.int64))
    assert_lockstep(fixed, wrench, 150)


def test_random_states_over_the_whole_range(paper_fixed):
    """One step from random states and wrenches anywhere in the 32-bit range: every narrowing
    saturates somewhere, and the core and the model still agree, counts included."""
    fixed, _, _ = paper_fixed
    rng = np.random.default_rng(20261214)
    for trial in range(40):
        state, wrench = random_raw_state(fixed, rng, trial)
        assert_lockstep(fixed, wrench, 2, state)


def random_raw_state(fixed, rng, trial: int):
    """A random raw state (y >= 0) and wrench: entries up to the whole 32-bit range, 2^24 or 2^12 by
    turns of ``trial``, the wrench over the whole range."""
    n, n_g = 3 * fixed.m, fixed.n_g
    magnitude = [Q_MAX, 2**24, 2**12][trial % 3]
    state = rng.integers(-magnitude, magnitude, size=fixed.state_size, endpoint=True)
    state[n : n + n_g] = np.abs(state[n : n + n_g])
    return state, rng.integers(-Q_MAX, Q_MAX, size=6, endpoint=True)


@settings(max_examples=examples(6))
@given(resistible_grasps(3, 10, frictions=st.sampled_from(["paraboloid", "pyramid:20"])))
def test_generated_grasps_every_step(problem):
    fixed, wrench, _ = fixed_problem(problem)
    assert_lockstep(fixed, wrench, 150)


def test_batch_model_equals_separate_cores():
    """A batch of loads (the paper's moving load at six angles) in one model run equals six cores."""
    fixed, _, setup = paper_fixed_problem("paraboloid")
    thetas = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    wrenches = np.stack([fixed.format.quantise(setup.scaling.wrench(paper_wrench(t))) for t in thetas])
    model = BitTrueModel([fixed] * len(thetas))
    model.set_wrench(wrenches)
    tolerance = deadband(fixed)
    batch_info = model.run(3000, tolerance)
    for i, wrench in enumerate(wrenches):
        core = CCore(fixed)
        core.set_wrench(wrench)
        info = core.run(3000, tolerance)
        assert np.array_equal(core.state, model.state[i])
        assert (info.steps, info.saturations, info.last_residual) == (
            batch_info.steps[i],
            batch_info.saturations[i],
            batch_info.last_residual[i],
        )
        assert info.status == "converged" and batch_info.status[i] == 0
