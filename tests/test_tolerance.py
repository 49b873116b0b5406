"""The vectorised Monte Carlo: ideal parts give the reference optimum, a batch gives what each of
its circuits gives alone, runaway circuits are reported, bad tolerances are refused."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from support import PAPER_MU, PAPER_NORMAL, PAPER_T, alone, built_circuit_at_rest

from circuit.diagram import fig1_diagram
from circuit.hardware import built_circuit, tolerance
from circuit.hardware.components import Scaling, clamp_resistor, design, nominal_parts, opamp_nonideal
from circuit.hardware.real_grasps import real_grasps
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
from circuit.network import network_rhs
from circuit.problem import Contact, GraspProblem, ProblemError, paper_example
from circuit.reference import reference_solve


@pytest.fixture(scope="module")
def paper_design():
    return design(paper_example())


def test_ideal_parts_settle_at_the_reference_optimum(paper_design):
    result = monte_carlo(paper_design, IDEAL_PARTS, samples=8)
    assert result.settled.all() and not result.diverged.any()
    # settled by their remaining motion at 300 RC (MONTE_CARLO_JUDGE_AFTER): 4.2e-7 and 6.1e-8 away
    assert result.force_error.max() <= 1e-6
    assert result.equilibrium_residual.max() <= 1e-7
    # the paraboloid's optimum slips under Coulomb: 0.494 N tangential on 0.6 * 0.4067 N normal
    assert result.ideal_slip_margin == pytest.approx(1 - PAPER_T / (PAPER_MU * PAPER_NORMAL["paraboloid"]), rel=1e-6)


def test_batch_equals_each_circuit_alone(paper_design):
    d = paper_design
    tol = Tolerances(resistor=0.02, capacitor=0.1, opamp_gain_min=1e4, opamp_gain_max=1e5)
    parts = sample_parts(d, tol, 3, np.random.default_rng(4))
    u, settled, _, _, _ = run_batch(d, parts)
    assert settled.all()
    for i in range(3):  # one circuit at a time, through scipy's DOP853
        one = nominal_parts(d)
        for name in vars(one):
            value = np.asarray(getattr(parts, name))
            setattr(one, name, value[i] if value.ndim else value)
        rest = built_circuit_at_rest(d, one.batch_of_one(), 3000, rtol=1e-11, atol=1e-13)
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


def _reference_rest(d, parts, duration, method="DOP853"):
    """Where the one circuit of ``parts`` (as built) is after ``duration`` time constants from
    zero, by a scipy integrator at a tight tolerance."""
    return built_circuit_at_rest(d, parts, duration, 1e-9, 1e-11 * d.problem.force_scale, method)


def test_a_step_cap_past_the_stability_edge_is_caught_by_the_error_control(paper_design, monkeypatch):
    # at 3 RC the Bogacki-Shampine map is unstable for the paper circuit's fast modes (its cap is
    # 0.79 RC): the error estimates reject those steps, each circuit's own cap takes over near
    # rest, and they settle where the circuit does
    d = paper_design
    parts = sample_parts(d, Tolerances(), 3, np.random.default_rng(0))
    monkeypatch.setattr(tolerance, "_step_size", lambda problem, state: (3.0, False))
    u, settled, _, diverged, how = run_batch(d, parts)
    assert how.longest_step == 3.0 and settled.all() and not diverged.any()
    for i in range(3):
        np.testing.assert_allclose(u[i], _reference_rest(d, alone(parts, i), 3000.0), rtol=0, atol=1e-6)


def test_a_circuit_that_runs_away_is_reported_as_diverged():
    # circuit 1 with every capacitor negative runs the circuit's time backwards: its stable
    # modes grow. Rails far beyond the divergence bound let it run away instead of saturating;
    # the other circuits of its batch settle as they would alone
    d = design(paper_example(), Scaling(volts_per_newton=1.0, rail=1e6))
    parts = sample_parts(d, Tolerances(), 3, np.random.default_rng(0))
    parts.capacitors[1] *= -1
    u, settled, _, diverged, _ = run_batch(d, parts)
    assert diverged.tolist() == [False, True, False]
    assert settled.tolist() == [True, False, True]
    for i in (0, 2):
        np.testing.assert_allclose(u[i], _reference_rest(d, alone(parts, i), 3000.0), rtol=0, atol=1e-6)


def test_capacitors_alone_leave_the_cone_where_the_ideal_circuit_rests():
    # a capacitor rescales its integrator's time, not the equilibrium: every circuit must end
    # where the exact circuit does (a scipy integration of it). A fixed RK4 step (1.21 RC, stable
    # at the optimum) ran these to the rails (force error 3.8): the smoothed vertex of the idle
    # contact, passed through on the way, is far faster. Two of them kept a two-step cycle of the
    # step map at the vertex until their cap was halved
    d = design(paper_example("cone"), Scaling(friction_margin=0.1))
    parts = sample_parts(d, replace(IDEAL_PARTS, capacitor=0.05), 6, np.random.default_rng(0))
    u, settled, _, diverged, _ = run_batch(d, parts)
    assert settled.all() and not diverged.any()
    exact = _reference_rest(d, nominal_parts(d).batch_of_one(), 3000.0)
    x_scale = np.abs(exact[: 3 * d.problem.m]).max()
    assert np.abs(u[:, : 3 * d.problem.m] - exact[: 3 * d.problem.m]).max() <= 1e-5 * x_scale


def test_a_circuit_faster_than_the_ideal_network_at_rest_still_comes_to_rest(monkeypatch):
    # circuit 0 of these cone circuits: at its own rest a cap of 0.89 RC (the ideal network's at
    # the exact cone's optimum) is past its stability edge (its own cap there is 0.37 RC), where
    # its state would jitter at the error tolerance; its own cap brings it to rest, at the state
    # scipy's LSODA finds (stiff: the vertex of the smoothed cone, passed through at the start, is fast)
    d = design(paper_example("cone"), Scaling(friction_margin=0.1))
    parts = alone(sample_parts(d, Tolerances(), 20, np.random.default_rng(0)), 0)
    monkeypatch.setattr(tolerance, "_step_size", lambda problem, state: (0.89, False))
    u, settled, _, _, how = run_batch(d, parts)
    assert how.longest_step == 0.89 and settled[0]
    np.testing.assert_allclose(u[0], _reference_rest(d, parts, 3000.0, "LSODA"), rtol=0, atol=1e-6)


def test_the_cone_design_holds_its_idle_contact_inside_coulombs_cone():
    # the paper's middle finger is idle at the optimum; the parts' spread gives it a few per cent
    # of the load, and a g processor's offset let it slip in 14 of 200 circuits (1.01 - 1.16 times
    # its friction limit) until the design widened the cone's smoothing to that offset
    d = design(paper_example("cone"), Scaling(friction_margin=0.1))
    assert any(note.startswith("cone smoothing") for note in d.notes)
    result = monte_carlo(d, Tolerances(), samples=100, seed=0)
    assert result.settled.all()
    assert result.summary()["holding_share"] == 1.0


def test_a_circuit_near_slipping_is_judged_when_its_verdict_is_resolved():
    # the paper's pyramid:20 build without a friction margin rests 1.2e-2 inside Coulomb's limit:
    # judged from 300 RC, circuits still 1e-3 from rest slipped in 10 of 500 (98.0 % holding); those
    # within UNDECIDED_MARGIN of slipping wait for JUDGE_AFTER, as one circuit's prediction does (1 of
    # 500 slips then)
    d = design(paper_example("pyramid:20"), Scaling(friction_margin=0.0))
    result = monte_carlo(d, Tolerances(), samples=500, seed=0)
    assert result.settled.all()
    assert result.summary()["holding_share"] >= 0.99
    late = result.settle_time >= tolerance.JUDGE_AFTER
    near = np.abs(result.slip_margin) < tolerance.UNDECIDED_MARGIN
    assert late.any() and not (near & (result.settle_time < tolerance.JUDGE_AFTER) & result.still_moving).any()


def test_pyramid_circuits_end_where_a_fine_step_reference_does():
    # pyramid:20 real grasp #0: a fixed RK4 step (1.21 RC) ran every circuit to the rails (force
    # error 3.5); the circuit as built, integrated by DOP853, ends about 0.3 from the optimum
    d = design(real_grasps(50, 12, "pyramid:20")[0], Scaling(friction_margin=0.1))
    parts = sample_parts(d, Tolerances(), 2, np.random.default_rng(0))
    u, settled, settle_time, _, how = run_batch(d, alone(parts, 0))
    end = settle_time[0] if settled[0] else how.max_time  # where the Monte Carlo stopped it
    rest = _reference_rest(d, alone(parts, 0), end)
    n_x = 3 * d.problem.m
    x, limit = d.forces(u[0, :n_x]), d.forces(rest[:n_x])
    assert np.linalg.norm(x - limit) <= 2 * tolerance.SETTLE_SHARE * np.linalg.norm(limit)
    assert saturated(d, alone(parts, 0), u).tolist() == saturated(d, alone(parts, 0), rest[None]).tolist()
    x_star = d.optimum_forces()
    assert np.linalg.norm(x - x_star) < 0.5 * np.linalg.norm(x_star)


def test_a_node_past_its_rail_is_seen_at_the_integrators_and_the_processors():
    # the paper's grasp at 1 V/N, rails +-12 V: x in newtons reaches a rail at 12 N, and the g
    # processor of a contact whose tangential force is 10 N gives 10^2 - mu n ~ 100 units, past
    # 12 V / b; each state alone, in a batch of one circuit (which takes any number of states)
    d = design(paper_example(), Scaling(volts_per_newton=1.0))
    rail_x, rail_y = d.scaling.rail / d.volts_per_newton, d.scaling.rail / d.volts_per_multiplier
    inside = d.optimum_state.copy()
    x_past, y_past, processor_past = inside.copy(), inside.copy(), inside.copy()
    x_past[0] = 1.01 * rail_x
    y_past[3 * d.problem.m] = 1.01 * rail_y
    processor_past[0] = 10.0
    assert abs(processor_past[0]) < rail_x and 10.0**2 > 2 * rail_y
    states = np.array([inside, x_past, y_past, processor_past])
    assert saturated(d, nominal_parts(d).batch_of_one(), states).tolist() == [False, True, True, True]


def test_the_circuits_rates_refuse_states_of_another_batch(paper_design):
    circuit = built_circuit.built(paper_design, sample_parts(paper_design, Tolerances(), 3, np.random.default_rng(0)))
    with pytest.raises(ValueError, match="u: expected 3 states, one per circuit"):
        circuit.rhs(np.zeros((2, paper_design.problem.state_size)))
    with pytest.raises(ValueError, match="batch of 3"):
        circuit.rates(np.array([0, 3]), np.zeros((2, paper_design.problem.state_size)))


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
def test_the_batched_circuit_is_the_block_diagram_but_for_its_y_stage(friction):
    # the Monte Carlo's own right-hand side against the generic compiled Fig. 1 diagram, on drawn
    # parts with the rails on, at states inside and past the rails (paper's weights and improved):
    # the x and z rates are the diagram's; the y stage is the clamp, which Fig. 1 has no block for
    # (tests/test_spice.py checks it against the op-amp netlist in ngspice)
    d = design(paper_example(friction))
    parts = sample_parts(d, Tolerances(), 16, np.random.default_rng(5))
    nonideal = opamp_nonideal(d, parts, rails=True)
    slew = built_circuit.slew_limit(d)
    fig1_blocks = {name: flaws for name, flaws in nonideal.items() if name != "clamp"}
    generic = fig1_diagram(d.problem, lam=1.0, nonideal=fig1_blocks).compile()
    batched = built_circuit.BatchedCircuit(d.problem, nonideal, slew)
    rail = d.scaling.rail / d.state_scale()
    u = np.random.default_rng(6).uniform(-1.2, 1.2, size=(16, d.problem.state_size)) * rail
    u[:8] *= 0.05  # half of them well inside the rails
    expected = np.clip(generic.rhs(u), -slew, slew)
    n_x, n_g = 3 * d.problem.m, d.problem.n_g
    xz = np.r_[0:n_x, n_x + n_g : d.problem.state_size]
    np.testing.assert_allclose(batched.rhs(u)[:, xz], expected[:, xz], rtol=1e-12, atol=1e-12 * np.abs(expected).max())


def _follow(motion, path, times, every=1):
    """Feed ``tolerance._Motion`` one circuit's forces path(t) every ``every`` steps (1: as
    ``_integrate`` does), checking every 5 steps; the check times at which it calls it settled."""
    settled_at = []
    for k, t in enumerate(times, start=1):
        state = np.zeros((1, motion.d.problem.state_size))
        state[0, : 3 * motion.d.problem.m] = path(t)
        if k % every == 0:  # what compiled_circuit.advance does at every step it takes
            forces = motion.d.forces(state[:, : 3 * motion.d.problem.m])
            motion.path += np.linalg.norm(forces - motion.forces, axis=1)
            motion.forces = forces
        if k % 5 == 0:
            motion.check(t, np.array([0]))
            if t >= tolerance.JUDGE_AFTER and motion.settled(np.array([0]))[0]:
                settled_at.append(t)
    return settled_at


def test_remaining_motion_of_a_geometric_decay_and_of_an_oscillation(paper_design):
    n_x = 3 * paper_design.problem.m
    limit, away = np.full(n_x, 1.0 / math.sqrt(n_x)), np.eye(n_x)[0]  # |limit| = 1, one unit away at t = 0
    times = np.arange(1.0, 4001.0)
    slow = 400.0  # x(t) = limit + away exp(-t / slow): exp(-t / slow) still to go at t
    decay = _follow(tolerance._Motion(paper_design, 1), lambda t: limit + away * math.exp(-t / slow), times)
    # by hand: within 1e-3 once exp(-t / 400) <= 1e-3 (t >= 400 ln 1000 = 2763.1 RC), and the last
    # tenth's move exp(-t / 400) (exp(t / 4000) - 1) <= 1e-3 too (t >= 2760.7 RC)
    moved = brentq(lambda t: math.exp(-t / slow) * math.expm1(0.1 * t / slow) - 1e-3, 1000.0, 4000.0)
    first = max(slow * math.log(1e3), moved)
    assert decay and abs(decay[0] - first) <= 5.0  # the first check past it (path linear between checks)
    assert decay == [t for t in times[4::5] if t >= decay[0]]  # and every check after

    # a 1e-3 oscillation a little slower than the checks: seen only at the checks it is a slow
    # swing that stops at its crest at 3000 RC, so it would look settled; followed at every step
    # its path grows as fast in every window (ratio 1), so it never is
    def ring(t):
        return limit + 1e-3 * away * math.sin(2 * math.pi * t * (1 / 5 - 1 / 12000))

    assert _follow(tolerance._Motion(paper_design, 1), ring, times, every=5)
    assert _follow(tolerance._Motion(paper_design, 1), ring, times) == []


def test_a_slow_circuit_is_settled_by_its_remaining_motion():
    # circuit 0 of these (the paper's grasp), built with capacitors 10 times larger: ten times
    # slower, at 4000 RC its rate is still above SETTLED_RATE; its forces' decay says it is
    # within 1e-3 of its limit earlier
    d = design(paper_example(), Scaling(friction_margin=0.1))
    parts = alone(sample_parts(d, Tolerances(), 12, np.random.default_rng(7)), 0)
    parts.capacitors = 10 * parts.capacitors
    u, settled, settle_time, _, _ = run_batch(d, parts)
    assert settled[0] and tolerance.JUDGE_AFTER < settle_time[0] < 4000.0
    rate = built_circuit.built(d, parts).rhs(u)
    assert np.linalg.norm(rate) / d.problem.force_scale > 1e3 * tolerance.SETTLED_RATE
    # the same circuit alone, run 5 times as long by scipy's DOP853: where it ends is its limit
    one = nominal_parts(d)
    for name in vars(one):
        value = np.asarray(getattr(parts, name))
        setattr(one, name, value[0] if value.ndim else value)
    rest = built_circuit_at_rest(d, one.batch_of_one(), 20000.0, rtol=1e-10, atol=1e-12)
    n_x = 3 * d.problem.m
    limit = d.forces(rest[:n_x])
    # the remaining motion is an estimate (a geometric decay of the forces' path): measured 1.006e-3
    assert np.linalg.norm(d.forces(u[0, :n_x]) - limit) <= 2 * tolerance.SETTLE_SHARE * np.linalg.norm(limit)
    # by its rate alone it does not settle within 4000 RC
    assert not run_batch(d, parts, max_time=4000.0, judge_after=math.inf)[1][0]


def test_monte_carlo_judges_from_300_rc_to_within_1e_2_of_where_its_circuits_rest():
    # 20 circuits of pyramid:20 real grasp #5 (m = 8), whose multipliers drift after the forces
    # look still: judged from MONTE_CARLO_JUDGE_AFTER, each circuit's forces lie within 1e-2 of
    # where they are at 8000 RC (measured at most 8.8e-3; judged from 200 RC, 1.1e-2)
    d = design(real_grasps(6, 12, "pyramid:20")[5], Scaling(friction_margin=0.1))
    parts = sample_parts(d, Tolerances(), 20, np.random.default_rng(0))
    n_x = 3 * d.problem.m
    judged, settled, settle_time, _, _ = run_batch(d, parts, judge_after=tolerance.MONTE_CARLO_JUDGE_AFTER)
    later = run_batch(d, parts, max_time=8000.0, judge_after=math.inf)[0]
    assert settled.all() and np.median(settle_time) < tolerance.JUDGE_AFTER
    rest = d.forces(later[:, :n_x])
    away = np.linalg.norm(d.forces(judged[:, :n_x]) - rest, axis=1) / np.linalg.norm(rest, axis=1)
    assert away.max() <= 1e-2


def test_circuits_that_keep_moving_are_not_settled():
    # pyramid:20 real grasp #0 is slow: at 4000 RC most of its circuits still move; each one not
    # settled then still has a rate above 1e-5 of the force scale per RC
    d = design(real_grasps(50, 12, "pyramid:20")[0], Scaling(friction_margin=0.1))
    parts = sample_parts(d, Tolerances(), 20, np.random.default_rng(0))
    u, settled, _, diverged, _ = run_batch(d, parts, max_time=4000.0)
    speed = np.linalg.norm(built_circuit.built(d, parts).rhs(u), axis=1)
    assert (~settled).any() and not diverged.any()
    assert np.all(speed[~settled] / d.problem.force_scale > 1e-5)


def test_a_slow_network_is_run_until_its_ideal_network_has_settled():
    # the ideal network of pyramid:20 real grasp #0, by scipy's LSODA from zero, comes within 1e-3
    # of the optimum only after about 14,000 RC: the Monte Carlo's run (DEFAULT_MAX_TIME) outlasts that,
    # and these circuits settle in it
    d = design(real_grasps(50, 12, "pyramid:20")[0], Scaling(friction_margin=0.1))
    _, settled, _, _, how = run_batch(d, sample_parts(d, Tolerances(), 4, np.random.default_rng(0)))
    optimum, n_x = d.optimum_state, 3 * d.problem.m
    ideal = solve_ivp(
        lambda t, u: network_rhs(d.problem, u),
        (0.0, how.max_time),
        np.zeros_like(optimum),
        method="LSODA",
        rtol=1e-9,
        atol=1e-12 * d.problem.force_scale,
    )
    assert np.linalg.norm(ideal.y[:n_x, -1] - optimum[:n_x]) <= 1e-3 * np.linalg.norm(optimum[:n_x])
    assert settled.all()


def test_a_circuit_settled_by_its_forces_while_a_multiplier_drifts_is_counted():
    # circuit 5 of these (the paper's pyramid:6 grasp) is stopped by its forces (and z) at 300 RC
    # while offsets still drift some multiplier; the other five meet the rate test (915 - 3030 RC)
    d = design(paper_example("pyramid:6"), Scaling(friction_margin=0.1))
    result = monte_carlo(d, Tolerances(), samples=6, seed=0)
    assert result.settled.all() and result.still_moving.tolist() == [False] * 5 + [True]
    assert not result.still_moving[~result.settled].any()
    assert result.summary()["still_moving_share"] == pytest.approx(result.still_moving.mean())
    assert "settled by their forces while some multiplier still moves" in result.text()


def test_a_circuit_whose_equilibrium_multipliers_still_creep_has_not_settled():
    # pyramid:20 real grasp #8 needs 95 N of squeeze for a 1.4 N load; its network's slowest mode
    # is about 1e-5 per RC. Circuits 0 and 4 of these have forces still to 1e-3 over 200 RC at
    # 2300 and 3400 RC while z creeps (the object is not balanced), 0.95 of the optimum's size
    # away from it; by 20,000 RC they are 0.80 away. They counted as settled before z was looked at
    d = design(real_grasps(50, 12, "pyramid:20")[8], Scaling(friction_margin=0.1))
    result = monte_carlo(d, Tolerances(), samples=6, seed=0, max_time=4000.0)
    assert (result.force_error > 0.5).all()
    assert not result.settled.any()


def test_a_clamp_diodes_leakage_holds_its_inactive_multiplier_at_minus_i_rs():
    # KCL at the clamp node of an inactive constraint (diode off): Y through Rs, int_y's input R0
    # at virtual ground and the diode's reverse current I give v = k Y + I (Rs || R0); int_y rests
    # where v = 0, i.e. Y = -I Rs (by hand, the 1 uA here makes it 5 mV)
    d = design(paper_example("pyramid:20"), Scaling(friction_margin=0.1))
    leakage = 1e-6
    parts = replace(nominal_parts(d), diode_leakage=leakage).batch_of_one()
    u = built_circuit_at_rest(d, parts, 2000.0, 1e-9, 1e-11 * d.problem.force_scale, "LSODA")
    p, n_x = d.problem, 3 * d.problem.m
    optimum = d.optimum_state[:n_x]
    inactive = p.constraints.g(optimum.reshape(p.m, 3)).ravel() < -1e-3 * np.abs(optimum).max()
    assert inactive.sum() >= 20
    y_volts = d.volts_per_multiplier * u[n_x : n_x + p.n_g]
    np.testing.assert_allclose(y_volts[inactive], -leakage * clamp_resistor(d), rtol=1e-3)
