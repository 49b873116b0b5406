"""ngspice runs of the generated netlists: the behavioural form settles to the reference optimum
(relative force error <= 1e-6) from zero on the paper's example and on generated grasps, its
transient follows circuit.simulate, and the op-amp form's error is what our finite-gain model
predicts. Needs the ``ngspice`` executable (Debian package ``ngspice``)."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import built_circuit_at_rest, examples, relative_error

from circuit.hardware.components import Scaling, design, nominal_parts
from circuit.hardware.spice import OptimumComparison, SpiceError, netlist, run, simulate_spice
from circuit.hardware.tolerance import IDEAL_PARTS, sample_parts
from circuit.problem import Contact, GraspProblem, ProblemError, paper_example, paper_theta, paper_wrench
from circuit.reference import reference_solve
from circuit.simulate import settle, simulate
from circuit.testing import resistible_grasps

TARGET = 1e-6  # relative force error of the behavioural netlist (docs/hardware.md)
TRANSIENT_AGREEMENT = 5e-5  # ngspice's transient against circuit.simulate, relative to the largest state


def generated_grasp(seed, m, friction):
    """m contacts on a sphere of radius 0.5 with tilted inward normals, loaded with f_ext = -G x0
    for forces x0 strictly inside both Coulomb's cone and the paraboloid (so resistible)."""
    rng = np.random.default_rng(seed)
    contacts, forces = [], []
    for _ in range(m):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        contact = Contact.make(0.5 * direction, -direction + 0.3 * rng.normal(size=3), rng.uniform(0.4, 1.0))
        normal = rng.uniform(0.3, 1.5)
        tangential = rng.uniform(0, 0.6) * min(contact.mu * normal, np.sqrt(contact.mu * normal))
        angle = rng.uniform(0, 2 * np.pi)
        contacts.append(contact)
        forces.append([tangential * np.cos(angle), tangential * np.sin(angle), normal])
    problem = GraspProblem(tuple(contacts), np.zeros(6), friction)
    return problem.with_wrench(-problem.G @ np.concatenate(forces))


def test_behavioural_paper_example_settles_to_the_optimum():
    p = paper_example()
    result = simulate_spice(design(p))
    assert relative_error(result.final[:9], reference_solve(p).x) <= TARGET
    assert np.all(result.final[9:12] >= -1e-9)  # Theorem 1: y stays >= 0 (to ngspice's tolerance)


def settles_in_ngspice_to_the_optimum(p):
    d = design(p, strict=False)  # the improved network where its setup exists, else the paper's
    settled = settle(d.problem, lam=1.0, tol=1e-9)  # only to know how long to run ngspice
    assert settled.success
    result = simulate_spice(d, t_end=1.5 * settled.time / d.scaling.lam)
    assert relative_error(d.forces(result.final[: 3 * p.m]), reference_solve(p).x) <= TARGET


@pytest.mark.parametrize("seed, m, friction", [(3, 10, "paraboloid")])
def test_behavioural_generated_grasps_settle_to_the_optimum(seed, m, friction):
    settles_in_ngspice_to_the_optimum(generated_grasp(seed, m, friction))


@settings(max_examples=examples(2))  # each example is an ngspice run of up to a few seconds
@given(resistible_grasps(min_contacts=2, max_contacts=10, frictions=st.sampled_from(["paraboloid", "pyramid:6"])))
def test_behavioural_grasps_of_the_testing_kit_settle_to_the_optimum(p):
    settles_in_ngspice_to_the_optimum(p)


def test_behavioural_cone_settles_to_the_float_models_equilibrium():
    # the reference solves the exact cone; the network (float and netlist) the smoothed one
    p = generated_grasp(2, 7, "cone")
    d = design(p, strict=False)
    settled = settle(d.problem, lam=1.0, tol=1e-11)
    result = simulate_spice(d, t_end=1.5 * settled.time / d.scaling.lam)
    assert relative_error(d.forces(result.final[:21]), d.forces(settled.u[:21])) <= TARGET


def test_transient_agrees_with_the_continuous_simulation():
    for p in (paper_example(), paper_example("pyramid:6")):  # the paper's weights, the improved network's
        d = design(p)
        result = simulate_spice(d, t_end=0.1)  # 100 time constants of the start-up from zero
        reference = simulate(d.problem, (0.0, 0.1), lam=d.scaling.lam).sol(result.t).T
        assert result.t[-1] == pytest.approx(0.1)
        # ngspice switches the rectifiers at slightly other times than the float model: 5e-5 of the largest state
        assert np.abs(result.states - reference).max() <= TRANSIENT_AGREEMENT * np.abs(reference).max()


def circuit_load(d):
    """The paper's moving load as the circuit's load inputs (the improved network's are L^-1 f_ext)."""
    to_inputs = d.load_map()
    return lambda t: to_inputs @ paper_wrench(paper_theta(t))


def test_moving_load_transient_agrees_with_the_continuous_simulation():
    for p in (paper_example(), paper_example("pyramid:6")):  # the paper's weights, the improved network's
        d = design(p)
        result = simulate_spice(d, t_end=2.0, load="paper")
        reference = simulate(d.problem, (0.0, 2.0), lam=d.scaling.lam, wrench=circuit_load(d))
        expected = reference.sol(result.t).T
        assert np.abs(result.states - expected).max() <= TRANSIENT_AGREEMENT * np.abs(expected).max()
        # the load moved: the final forces differ from the static optimum at theta = 0
        assert relative_error(d.forces(result.final[:9]), reference_solve(p).x) > 1e-3


def predicted_equilibrium(d, parts):
    """Our model of the op-amp circuit (circuit.hardware.built_circuit), integrated to rest."""
    return built_circuit_at_rest(d, parts.batch_of_one(), 3000, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("gain, rounded", [(1e4, False), (1e5, True)])
def test_opamp_form_error_matches_the_finite_gain_model(gain, rounded):
    p = paper_example()
    d = design(p)
    x_star = reference_solve(p).x
    parts = nominal_parts(d, rounded=rounded, opamp_gain=gain)
    # the clamps' own finite gain (v within (v + Vd) / A of gn) is not in the model: at A = 1e4 it
    # is 0.18 of the prediction; at a real OPA4192's A >= 1e6 it is below 1 uV, 1/25 of its offset
    parts.opamp_gain = np.r_[np.full(d.opamp_count - p.n_g, gain), np.full(p.n_g, 1e8)]
    spice_x = simulate_spice(d, "opamp", parts=parts).final[:9]
    model_x = predicted_equilibrium(d, parts)[:9]
    predicted = np.linalg.norm(model_x - x_star)
    assert predicted > 10 / gain * 0.1  # finite gain does cost accuracy, of order 1/A
    # within 1 % of the prediction: the diodes' 3 pA leakage, which nominal parts leave out, is far below it
    assert np.linalg.norm(spice_x - model_x) <= 0.01 * predicted


def test_opamp_form_with_toleranced_resistors_matches_the_tolerance_model():
    # one Monte Carlo sample of 1 % resistors: ngspice and our model of that circuit agree
    p = paper_example()
    d = design(p)
    parts = sample_parts(d, replace(IDEAL_PARTS, resistor=0.01), 1, np.random.default_rng(11))
    ohms = parts.resistors[0]
    one_part = nominal_parts(d, opamp_gain=1e5)
    one_part.resistors = ohms
    spice_x = simulate_spice(d, "opamp", parts=one_part).final[:9]
    one = nominal_parts(d, opamp_gain=1e5)
    one.resistors = ohms
    model_x = predicted_equilibrium(d, one)[:9]
    x_star = reference_solve(p).x
    assert np.linalg.norm(model_x - x_star) > 1e-3  # the resistors matter
    assert np.linalg.norm(spice_x - model_x) <= 0.2 * np.linalg.norm(model_x - x_star)  # the clamps' finite gain


def test_ngspice_failure_quotes_the_explaining_log_line():
    d = design(paper_example())
    broken = netlist(d).replace("V=min(V(gn", "V=minn(V(gn", 1)
    with pytest.raises(SpiceError, match="no such function 'minn'"):
        run(d, broken)


def test_netlist_bad_input_is_refused():
    d = design(paper_example())
    with pytest.raises(ProblemError, match="--form"):
        netlist(d, "transistor")
    with pytest.raises(ProblemError, match="t_end"):
        netlist(d, t_end=-1.0)
    with pytest.raises(ProblemError, match="load"):
        netlist(d, load="sideways")
    with pytest.raises(ProblemError, match="opamp_gain"):
        netlist(d, "opamp", parts=nominal_parts(d, opamp_gain=0.5))
    wrong = nominal_parts(d)
    wrong.resistors = np.array([1.0, 2.0])
    with pytest.raises(ProblemError, match="resistors"):
        netlist(d, "opamp", parts=wrong)


def test_netlist_text_is_deterministic_and_names_the_parts():
    d = design(paper_example(), Scaling(lam=1000.0))
    text = netlist(d, "opamp", parts=nominal_parts(d, rounded=True, opamp_gain=1e7))
    assert text == netlist(d, "opamp", parts=nominal_parts(d, rounded=True, opamp_gain=1e7))
    assert ".tran" in text and " uic" in text and "wrdata" in text
    for r in d.resistors:  # every designed resistor is in the netlist with its E96 value
        assert f"\n{r.ref} " in text and f"{r.rounded:.17g}" in text


def test_a_slow_mode_is_not_taken_for_rest():
    from circuit.hardware.spice import SETTLE_SHARE, remaining_motion

    t = np.linspace(0.0, 1.0, 2001)
    final = np.array([1.0, 2.0, 2.0])  # |final| = 3
    fast = final + 0.5 * np.exp(-t / 0.01)[:, None]  # at rest long before the end
    slow = final + np.outer(np.exp(-t / 2.0), [0.3, 0.0, 0.0])  # moves 1.4 % per window, half of 0.3 still to go
    assert remaining_motion(t, fast) == 0.0
    # the estimate is the way the last tenth's mean has to go: 0.3 * 20 * (exp(-0.45) - exp(-0.5))
    left = 0.3 * 20 * (np.exp(-0.45) - np.exp(-0.5)) / np.linalg.norm(slow[-1])
    assert remaining_motion(t, slow) == pytest.approx(left, rel=0.01) and left > SETTLE_SHARE
    assert remaining_motion(t, final + np.outer(t, [0.01, 0, 0])) == np.inf  # a drift that does not slow down


def test_a_ripple_about_rest_is_rest_and_a_slow_mode_under_it_is_not():
    from circuit.hardware.spice import REST, SETTLE_SHARE, remaining_motion

    t = np.sort(np.random.default_rng(3).uniform(0.0, 1.0, 20001))  # uneven steps, as ngspice takes them
    final = np.array([1.0, 2.0, 2.0])
    # 5 REST of the forces peak to peak, 26 periods per window (the clamps' limit cycle, measured)
    ripple = np.outer(np.sin(2 * np.pi * t / 0.0038), [7.5 * REST, 0.0, 0.0])
    assert remaining_motion(t, final + ripple) == 0.0
    slow = np.outer(np.exp(-t / 2.0), [0.3, 0.0, 0.0])
    assert remaining_motion(t, final + slow + ripple) > SETTLE_SHARE


def test_a_run_at_rest_far_from_the_optimum_is_not_solved():
    # at rest (settled early, nothing left to go) but half the optimum away: the nominal parts
    # explain 1e-3 at most, so the run has not computed the forces
    at_rest = OptimumComparison(force_error=0.5, settle_seconds=0.1, run_seconds=4.0)
    assert at_rest.settled and not at_rest.solved
    assert at_rest.text().startswith("not at the optimum:") and "5.000e-01" in at_rest.text()
    close = OptimumComparison(force_error=4e-4, settle_seconds=0.1, run_seconds=4.0)
    assert close.solved and close.text().startswith("force error against the optimum")


def opamp_response(d, circuit: str, t_end: float, node: str) -> tuple[np.ndarray, np.ndarray]:
    """(time, V(node)) of a small test circuit around the op-amp macromodel of the netlists."""
    import subprocess
    import tempfile
    from pathlib import Path

    from circuit.hardware.parts import OPA4192
    from circuit.hardware.spice import PART_OPTIONS, _part_models

    text = "\n".join(
        ["* op-amp model test", *_part_models(d, OPA4192), circuit, PART_OPTIONS, f".tran 1e-9 {t_end:g} 0 1e-9"]
        + [".control", "run", f"wrdata out.txt v({node})", "quit", ".endc", ".end"]
    )
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "test.cir").write_text(text + "\n")
        subprocess.run(["ngspice", "-b", "test.cir"], cwd=folder, capture_output=True, timeout=60, check=True)
        data = np.loadtxt(Path(folder) / "out.txt", ndmin=2)
    return data[:, 0], data[:, 1]


def test_opamp_model_slews_at_its_datasheet_rate_and_saturates_at_its_swing():
    from circuit.hardware.parts import OPA4192, SUPPLY_VOLTS

    d = design(paper_example())
    # a follower given a 10 V step: the output ramps at the slew rate between 2 V and 8 V
    t, out = opamp_response(d, "Vin in 0 PWL(0 0 1u 0 1.001u 10)\nXf in out out opamp", 3e-6, "out")
    ramp = (out > 2) & (out < 8)
    slope = np.polyfit(t[ramp], out[ramp], 1)[0]
    assert slope == pytest.approx(OPA4192.slew, rel=0.01)
    # open loop with 1 mV to 1 V of overdrive: the output rests within 35 mV inside its swing
    swing = SUPPLY_VOLTS - OPA4192.swing
    for overdrive in (1e-3, 1e-2, 1.0):
        t, out = opamp_response(d, f"Vin in 0 DC {overdrive:g}\nXo in 0 out opamp", 5e-6, "out")
        assert swing - 0.035 < out[-1] <= swing + 1e-6, overdrive
        t, out = opamp_response(d, f"Vin in 0 DC {-overdrive:g}\nXo in 0 out opamp", 5e-6, "out")
        assert -swing - 1e-6 <= out[-1] < -swing + 0.035, overdrive
