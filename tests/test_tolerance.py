"""The vectorised Monte Carlo: ideal parts give the reference optimum, a batch gives what each of
its circuits gives alone, runaway circuits are reported, bad tolerances are refused."""

import math

import numpy as np
import pytest
from support import PAPER_MU, PAPER_NORMAL, PAPER_T, integrate_to_rest

from circuit.diagram import fig1_diagram
from circuit.hardware import tolerance
from circuit.hardware.components import Scaling, design, nominal_parts, opamp_nonideal
from circuit.hardware.tolerance import (
    IDEAL_PARTS,
    Tolerances,
    histogram_png,
    monte_carlo,
    run_batch,
    sample_parts,
    saturated,
    sensitivity,
)
from circuit.problem import Contact, GraspProblem, ProblemError, paper_example
from circuit.reference import reference_solve


@pytest.fixture(scope="module")
def paper_design():
    return design(paper_example())


def test_ideal_parts_settle_at_the_reference_optimum(paper_design):
    result = monte_carlo(paper_design, IDEAL_PARTS, samples=8)
    assert result.settled.all() and not result.diverged.any()
    assert result.force_error.max() <= 1e-7
    assert result.equilibrium_residual.max() <= 1e-8
    # the paraboloid's optimum slips under Coulomb: 0.494 N tangential on 0.6 * 0.4067 N normal
    assert result.ideal_slip_margin == pytest.approx(1 - PAPER_T / (PAPER_MU * PAPER_NORMAL["paraboloid"]), rel=1e-6)


def test_batch_equals_each_circuit_alone(paper_design):
    d = paper_design
    p = d.problem
    tol = Tolerances(resistor=0.02, capacitor=0.1, opamp_gain_min=1e4, opamp_gain_max=1e5)
    parts = sample_parts(d, tol, 3, np.random.default_rng(4))
    u, settled, _, _, _ = run_batch(d, parts)
    assert settled.all()
    for i in range(3):  # one circuit at a time, through scipy's LSODA
        one = nominal_parts(d)
        for name in vars(one):
            value = np.asarray(getattr(parts, name))
            setattr(one, name, value[i] if value.ndim else value)
        circuit = fig1_diagram(p, lam=1.0, nonideal=opamp_nonideal(d, one)).compile()
        rest = integrate_to_rest(circuit, np.zeros(p.state_size), 3000, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(u[i], rest, rtol=0, atol=1e-7)


def test_monte_carlo_is_seeded_and_reports_progress(paper_design):
    messages = []
    a = monte_carlo(paper_design, samples=16, seed=5, progress=messages.append)
    b = monte_carlo(paper_design, samples=16, seed=5)
    np.testing.assert_array_equal(a.force_error, b.force_error)
    assert messages and messages[0].startswith("tolerance:")
    summary = a.summary()
    assert summary["samples"] == 16 and 0 <= summary["settled_share"] <= 1
    # 1 % resistors do move the answer, and the object is still balanced to about that level
    assert 1e-4 < summary["force_error"]["median"] < 0.5
    assert summary["equilibrium_residual"]["max"] < 0.1


def test_runaway_is_retried_with_a_shorter_step_and_then_reported(paper_design, monkeypatch):
    d = paper_design
    parts = sample_parts(d, Tolerances(), 3, np.random.default_rng(0))
    monkeypatch.setattr(tolerance, "_step_size", lambda problem, state: 3.0)  # unstable for the fast modes
    messages = []
    u, settled, _, diverged, _ = run_batch(d, parts, progress=messages.append)
    assert settled.all() and not diverged.any()  # at 3.0 and 1.5 RC they ran away; at 0.75 RC they settle
    assert sum("ran away at step" in m for m in messages) == 2
    assert not saturated(d, parts, u).any()
    # with no retries, the unstable integration runs into the rails and never settles: reported
    monkeypatch.setattr(tolerance, "RETRIES", 0)
    u, settled, _, diverged, _ = run_batch(d, parts, max_time=300.0)
    assert not settled.any()
    assert np.all(np.isfinite(u))
    assert saturated(d, parts, u).all() or diverged.all()


def test_capacitors_do_not_move_the_equilibrium_but_resistors_do(paper_design):
    # settled to 1e-6 (not 1e-9) to keep the test short: errors below ~1e-5 are settling, not parts
    ranking = {row[0].strip(): row[1] for row in sensitivity(paper_design, samples=4, settle_tol=1e-6).rows}
    assert set(ranking) >= {
        "resistors",
        "capacitors",
        "op-amp gain",
        "op-amp offset",
        "multiplier gain",
        "multiplier offset",
        "resistors: weights Q, G, G'",
        "resistors: inverters",
    }
    assert ranking["capacitors"] <= 1e-5  # a per-integrator gain only rescales time
    assert ranking["resistors"] >= 1e-3


@pytest.mark.parametrize(
    "field, value", [("resistor", -0.01), ("capacitor", 1.5), ("opamp_offset", math.nan), ("opamp_gain_min", 0.5)]
)
def test_bad_tolerances_are_refused(paper_design, field, value):
    with pytest.raises(ProblemError, match=f"^{field}:"):
        monte_carlo(paper_design, Tolerances(**{field: value}), samples=2)
    with pytest.raises(ProblemError, match="samples"):
        monte_carlo(paper_design, samples=0)


def test_histogram_png(paper_design, tmp_path):
    result = monte_carlo(paper_design, samples=4)
    path = tmp_path / "mc.png"
    histogram_png(result, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_infeasible_problem_is_refused():
    # one finger under the object, pushing up (normal +z), asked to hold a load pushing up too:
    # it would have to pull
    p = GraspProblem((Contact.make([0, 0, 0], [0, 0, 1], 0.5),), [0, 0, 1.0, 0, 0, 0])
    assert reference_solve(p).status == "infeasible"
    with pytest.raises(ProblemError, match="^problem:"):
        monte_carlo(design(p), samples=2)


def test_a_node_at_the_rail_is_reported(paper_design):
    # 8 V/N on +-9 V: the load fits (7.9 V) but z3 would need 1.164 * 8 = 9.3 V
    p = paper_design.problem
    tight = design(p, Scaling(volts_per_newton=8.0, rail=9.0))
    result = monte_carlo(tight, IDEAL_PARTS, samples=2, max_time=600.0)
    assert result.saturated.all() and result.summary()["saturated_share"] == 1.0
    assert result.force_error.min() > 1e-3  # held at the rail, it cannot reach the optimum
    assert not monte_carlo(paper_design, IDEAL_PARTS, samples=2).saturated.any()


@pytest.mark.parametrize("friction", ["paraboloid", "pyramid:6", "cone"])
def test_the_batched_circuit_is_the_block_diagram(friction):
    # the Monte Carlo's own right-hand side against the generic compiled Fig. 1 diagram, on drawn
    # parts with the rails on, at states inside and past the rails (paper's weights and improved)
    d = design(paper_example(friction))
    parts = sample_parts(d, Tolerances(), 16, np.random.default_rng(5))
    nonideal = opamp_nonideal(d, parts, rails=True)
    slew = tolerance.slew_limit(d)
    generic = fig1_diagram(d.problem, lam=1.0, nonideal=nonideal).compile()
    batched = tolerance.BatchedCircuit(d.problem, nonideal, slew)
    rail = d.scaling.rail / d.state_scale()
    u = np.random.default_rng(6).uniform(-1.2, 1.2, size=(16, d.problem.state_size)) * rail
    u[:8] *= 0.05  # half of them well inside the rails
    expected = np.clip(generic.rhs(u), -slew, slew)
    np.testing.assert_allclose(batched.rhs(u), expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())
