"""Real grasps through the hardware path: automatic components, real-part ngspice runs, the BOM's
coverage, and the Python Monte Carlo against ngspice on the same sampled circuits."""

import dataclasses
import math

import numpy as np
import pytest
from support import alone, built_circuit_at_rest

from circuit import reference
from circuit.friction import Cone
from circuit.hardware import components, tolerance
from circuit.hardware.components import (
    DROP_RATIO,
    FRICTION_MARGIN,
    Scaling,
    bill_of_materials,
    bom_csv,
    design,
    nominal_parts,
    opamp_nonideal,
    processor_resistors,
    processor_scales,
    rail_check,
)
from circuit.hardware.real_grasps import real_grasps, sphere_1kg_4_contacts
from circuit.hardware.spice import SETTLE_SHARE, against_optimum, netlist, run
from circuit.hardware.tolerance import IDEAL_PARTS, MAX_STEP, Tolerances, monte_carlo, run_batch, sample_parts
from circuit.preconditioning import EquivalentProblem
from circuit.problem import Contact, GraspProblem, ProblemError, paper_example
from circuit.reference import ReferenceSolverError, reference_solve
from gfonet.cli import main

GRASPS = [g for g in real_grasps(12, seed=3) if reference_solve(g).status == "optimal"][:3]
# pyramid:20 grasps of the sweep's generator (seed 12) that the improved network builds: m = 4 and 5
PYRAMID_GRASPS = [real_grasps(3, seed=12, friction="pyramid:20")[k] for k in (1, 2)]


@pytest.mark.parametrize(
    "grasp",
    GRASPS + PYRAMID_GRASPS + [sphere_1kg_4_contacts("pyramid:20")],
    ids=lambda g: f"{g.friction.name}-m{g.m}",
)
def test_real_part_netlist_settles_at_the_optimum(grasp):
    d = design(grasp, Scaling(friction_margin=0.1))  # no other flags: every value chosen for the grasp
    assert d.network_name == ("paper" if grasp.friction.name == "paraboloid" else "improved")
    text = netlist(d, "opamp")
    assert "opamp vos=" in text and "ad633" in text.lower() and "DBAS116" in text
    comparison = against_optimum(d, run(d, text))
    # the real parts' own error (diode leakage, finite gain) is far inside the Monte Carlo's budget
    # (a few per cent); a pyramid:20 grasp has the leakage of 20 clamp diodes per contact (measured:
    # 6.7e-7 to 2.9e-6 for these paraboloids, 4.8e-7 to 9.5e-6 for the pyramids; with 1N4148s, whose
    # model leaks 2.5 nA, the pyramids' were up to 4.2e-4)
    assert comparison.force_error < (2e-5 if grasp.friction.name == "paraboloid" else 1e-4), comparison.text()
    assert comparison.settled and comparison.settle_seconds > 0, comparison.text()  # within 80 % of the run


def test_bom_covers_every_weight_and_processor():
    for p in (paper_example(), paper_example("pyramid:20"), sphere_1kg_4_contacts(), sphere_1kg_4_contacts("cone")):
        d = design(p)  # the paper's weights for the paraboloid, the improved network's for the others
        lines = bill_of_materials(d)
        resistors = sum(line.quantity for line in lines if line.category == "resistor")
        stages = {"paraboloid": 3, "cone": 3}.get(p.friction.name, 3 + p.friction.per_contact) * p.m
        kept_scales = [s for s in processor_scales(d) if abs(s.gain) >= DROP_RATIO]
        assert len(processor_resistors(d)) == len(kept_scales) > 0
        assert resistors == len(d.resistors) + len(kept_scales) + stages
        assert {line.category for line in lines} >= {"op-amp", "DAC", "ADC", "reference", "power", "diode"}
        assert all(line.part and line.quantity > 0 for line in lines)
        header = bom_csv(d).splitlines()[0]
        assert header.startswith("Line,Quantity,Manufacturer,Manufacturer Part Number")


def test_the_improved_network_is_built_by_default_and_the_paper_weights_on_request():
    pyramid = paper_example("pyramid:20")
    d = design(pyramid)
    assert d.network_name == "improved" and not d.notes
    # the whitening is on the DAC side: the load inputs are L^-1 f_ext, the z weights L^-1 G S
    pre = d.network.preconditioner
    np.testing.assert_allclose(d.load_map() @ pyramid.wrench, d.problem.wrench, atol=1e-12)
    in_units = components.circuit_problem_of(pyramid, 0.0)  # lengths in the circuit's unit, G as given
    np.testing.assert_allclose(pre.whitening @ d.problem.G, in_units.G * np.repeat(pre.contact_scale, 3), atol=1e-12)
    np.testing.assert_allclose(pre.whitening @ d.problem.wrench, in_units.wrench, atol=1e-12)
    dac = next(line for line in bill_of_materials(d) if line.category == "DAC")
    assert "L^-1 f_ext" in dac.role
    assert design(pyramid, network="paper").network_name == "paper"
    # the paraboloid: the paper's weights by default; asked for the improved network, which the
    # envelope setup refuses on the paper's example, it says so and builds the paper's
    assert design(paper_example()).network_name == "paper"
    refused = design(paper_example(), network="improved")
    assert refused.network_name == "paper"
    [note] = refused.notes
    assert note.startswith("network: the paper's weights (the improved network's setup was refused: envelope: ")
    assert "no squeeze keeps every contact inside its friction limit" in note
    with pytest.raises(ProblemError, match="network: expected one of auto, improved, paper"):
        design(pyramid, network="fast")


def test_an_unresistible_grasp_is_refused_as_such():
    finger = (Contact.make([0, 0, -0.05], [0, 0, 1], 0.5),)
    problem = GraspProblem(finger, [1.0, 0, -9.81, 0, 0, 0.0])
    with pytest.raises(ProblemError, match="this grasp cannot hold the load"):
        design(problem)


def test_the_commands_answer_cannot_hold_with_exit_1(tmp_path, capsys):
    grasp = real_grasps(1, seed=12)[0]  # the sweep's first grasp: 3 fingers on a sphere, paraboloid
    path = tmp_path / "grasp.json"
    grasp.save(path)
    for argv in (["bom"], ["netlist", "--form", "opamp", "--run"], ["tolerance", "--json"]):
        assert main([argv[0], str(path), *argv[1:]]) == 1
        assert "this grasp cannot hold the load" in capsys.readouterr().err


def test_sphere_1kg_tolerance_runs_and_holds():
    d = design(sphere_1kg_4_contacts("pyramid:20"), Scaling(friction_margin=0.1))
    result = monte_carlo(d, samples=64, seed=1)
    assert result.settled.all()
    assert result.summary()["holding_share"] >= 0.99


@pytest.mark.parametrize(
    "problem, count", [(paper_example(), 20), (paper_example("pyramid:6"), 6)], ids=["paper", "improved"]
)
def test_python_monte_carlo_agrees_with_ngspice_on_sampled_circuits(problem, count):
    d = design(problem, Scaling(friction_margin=0.1))  # the paper's weights, then the improved network's
    assert d.network_name == ("paper" if problem.friction.name == "paraboloid" else "improved")
    parts = sample_parts(d, Tolerances(), count, np.random.default_rng(7))
    u, settled, settle_time, _, _ = run_batch(d, parts)
    assert settled.sum() >= count - 1
    x_star = d.optimum_forces()
    n_x = 3 * d.problem.m
    for i in np.nonzero(settled)[0]:
        one = type(parts)(**{k: (np.asarray(v)[i] if np.ndim(v) else v) for k, v in vars(parts).items()})
        length = max(600.0, settle_time[i]) / d.scaling.lam  # as long as the Python circuit ran
        spice_x = d.forces(run(d, netlist(d, "opamp", parts=one, t_end=length)).final[:n_x])  # newtons
        python_x = d.forces(u[i, :n_x])
        python_error = np.linalg.norm(python_x - x_star)
        assert np.linalg.norm(spice_x - python_x) <= max(0.2 * python_error, 1e-4), i


def test_kicad_netlist_has_every_part_and_connects_every_pin_once(tmp_path):
    from circuit.hardware.kicad import kicad_netlist

    d = design(paper_example())
    text = kicad_netlist(d)
    assert text.startswith("(export (version D)") and text.count("(") == text.count(")")
    for r in d.resistors:
        assert f'(comp (ref "{r.ref}")' in text
    pins = [line for line in text.splitlines() if line.strip().startswith("(net ")]
    nodes = [node for line in pins for node in line.split("(node ")[1:]]
    assert len(nodes) == len(set(nodes))  # no pin on two nets
    assert 2 * len(d.resistors) <= len(nodes)
    nets = {line.split('(name "')[1].split('"')[0]: line for line in pins}
    for k in range(1, d.problem.n_g + 1):  # BAS116 SOT-23: anode 1 at v, cathode 3 at the op-amp
        assert f'(node (ref "D{k}") (pin "1"))' in nets[f"v{k}"] and f'(node (ref "D{k}") (pin "3"))' in nets[f"oc{k}"]
        assert f'(ref "CD{k}")' in nets[f"v{k}"] and f'(ref "CD{k}")' in nets[f"oc{k}"]


# --- causes of the failures found by scripts/hardware_sweep.py on real_grasps(50, seed=12) -------
SWEEP_GRASPS = real_grasps(11, seed=12)  # the sweep's first grasps (the same generator and seed)


def test_millivolt_signals_rest_at_the_optimum_with_low_leakage_clamps():
    # pyramid:20 real grasp #4 (m = 7, 140 clamps, x nodes at most 11 mV): 1N4148W diodes (2.5 nA)
    # held its 113 inactive multipliers at -11 uV and the forces 2.07e-2 from the optimum; BAS116s
    # alone (2 pF) let the nearly-off clamps' op-amps relax between their rails, and 600 RC took
    # minutes of ngspice; with 10 pF across each diode it rests 1.5e-4 away in about 10 s
    d = design(real_grasps(5, seed=12, friction="pyramid:20")[4], Scaling(friction_margin=0.1))
    text = netlist(d, "opamp")
    assert text.count(" DBAS116\n") == text.count("\nCD") == d.problem.n_g == 140
    comparison = against_optimum(d, run(d, text))
    assert comparison.force_error < 1e-3, comparison.text()


def test_netlist_run_lengthens_a_run_past_where_the_model_predicted_rest(tmp_path, capsys):
    # pyramid:20 real grasp #26: the Python model settles in 1290 RC, the ngspice circuit, a
    # multiplier drifting until its clamp switches, at about 3900 RC; runs of 1935 and (capped)
    # 4000 RC ended "not settled", the 7740 RC rerun rests 1.04e-5 from the optimum
    path = tmp_path / "grasp.json"
    real_grasps(27, seed=12, friction="pyramid:20")[26].save(path)
    code = main(["netlist", str(path), "--form", "opamp", "--run"])
    out = capsys.readouterr().out
    assert code == 0 and "ngspice again for 7740 time constants" in out, out[-600:]


def test_automatic_volts_per_newton_is_lowered_until_every_node_fits():
    # m = 7, 15 N: the load envelope's estimate (forces) chose 0.2 V/N, and the paraboloid's y reached
    # 10.4 V; the largest that fits is 0.177 V/N, so the design takes 0.15 (E12, rounded down)
    d = design(SWEEP_GRASPS[10], Scaling(friction_margin=FRICTION_MARGIN))
    assert any(note.startswith("volts per newton:") for note in d.notes)
    assert d.volts_per_newton == 0.15
    report = rail_check(d)
    assert report.ok, report.text()
    assert report.peaks == pytest.approx(d.rail_report.peaks, rel=1e-9)  # the kept report is this design's


def test_a_stiff_network_takes_rosenbrock_steps_that_follow_radau():
    # m = 5, y* up to 6371: modes from 1.3e4 to 0.01 per RC, so the explicit pair's stable step
    # would be below 1e-4 RC (this grasp was refused before). Each circuit's state at 300 RC, in
    # mid-transient, against scipy's Radau on the same circuit's right-hand side (measured: within
    # 1.0e-6 of its size)
    d = design(SWEEP_GRASPS[2], Scaling(friction_margin=FRICTION_MARGIN))
    parts = sample_parts(d, Tolerances(), 3, np.random.default_rng(1))
    u, _, _, _, how = run_batch(d, parts, tol=0.0, max_time=300.0, judge_after=math.inf)
    assert how.implicit and how.method == "modified Rosenbrock 2(3)"
    for b in range(3):
        radau = built_circuit_at_rest(d, alone(parts, b), 300.0, 1e-9, 1e-9 * d.problem.force_scale, "Radau")
        np.testing.assert_allclose(u[b], radau, rtol=0, atol=1e-5 * np.linalg.norm(radau))


def test_ideal_parts_of_a_stiff_network_come_to_rest_at_the_optimum():
    # cone real grasp #19 (m = 4): modes from 2.2e3 to 0.0024 per RC, an active contact near the
    # smoothed tip. Rosenbrock's steps of up to 2 RC, L-stable, leave the circuit where it rests:
    # both settle (at 2910 RC) 9.9e-4 from the optimum, within the remaining motion's SETTLE_SHARE
    d = design(real_grasps(20, seed=12, friction="cone")[19], Scaling(friction_margin=FRICTION_MARGIN))
    result = monte_carlo(d, IDEAL_PARTS, samples=2)
    assert result.method == "modified Rosenbrock 2(3)" and result.longest_step == MAX_STEP
    assert result.settled.all()
    assert result.force_error.max() <= 2 * SETTLE_SHARE
    assert result.equilibrium_residual.max() <= SETTLE_SHARE


def test_circuits_stiff_near_rest_switch_to_rosenbrock_and_follow_radau(monkeypatch):
    # cone real grasp #43 (m = 4, the paper's weights, 5 % margin), its smoothing capped at 2 % of
    # the force scale (with the design's 5 % every circuit takes Rosenbrock's steps from the
    # start, so nothing would switch): the ideal network's cap is
    # 0.69 RC, but near rest some circuits' own caps fall to the 2e-3 RC floor, where the explicit
    # pair jittered (none of 20 Monte Carlo circuits settled in 20,000 RC, 730 s of CPU; with the
    # switch all 20 settle, at a median 3025 RC). Which circuits switch hangs on a step rejected
    # near rest, so on rounding: where this test was written circuit 1 kept the explicit pair, on an AMD
    # EPYC both switch. Either way, at 4000 RC each is where scipy's Radau has it (measured: 2.3e-10
    # and 3.1e-6 of the forces' size)
    monkeypatch.setattr(components, "SMOOTHING_CAP", 0.02)
    d = design(real_grasps(50, seed=12, friction="cone")[43], Scaling(friction_margin=FRICTION_MARGIN))
    parts = sample_parts(d, Tolerances(), 2, np.random.default_rng(0))
    how = tolerance._integration(d, 0.0, 4000.0, math.inf)
    run = tolerance._integrate(d, parts, how)
    assert not how.implicit and run.rosenbrock[0]
    n_x = 3 * d.problem.m
    for b in range(2):
        x = built_circuit_at_rest(d, alone(parts, b), 4000.0, 1e-8, 1e-10 * d.problem.force_scale, "Radau")[:n_x]
        assert np.linalg.norm(run.u[b, :n_x] - x) <= 1e-4 * np.linalg.norm(x)
    result = monte_carlo(d, Tolerances(), samples=2, seed=0, max_time=4000.0)  # the same two circuits
    assert result.rosenbrock.tolist() == run.rosenbrock.tolist()
    assert result.summary()["rosenbrock_share"] == np.mean(run.rosenbrock)
    # the text counts the circuits that switched (it said nothing when all of them had)
    for count, circuits in ((1, "1 circuit"), (2, "2 circuits")):
        switched = dataclasses.replace(result, rosenbrock=np.arange(2) < count)
        assert f"; {circuits} stiff near rest took modified Rosenbrock 2(3) steps up to 2 RC" in switched.text()


def test_a_circuit_problem_the_reference_cannot_solve_is_refused_with_the_reason(tmp_path, capsys, monkeypatch):
    # Clarabel can end 'almost solved' on a circuit's problem near the edge of holding (cone real
    # grasp #43 with no friction margin did, before the envelope's bounds were solved at its
    # vertices): there is then no optimum to choose the scaling by. That was an internal error
    # (exit 3); it is a refusal with the reason. Here the reference fails so on the improved
    # network's problem of the sphere's cone (the grasp's own problem, checked first, solves)
    solve = reference.reference_solve

    def almost_solved(problem, refine=True, smoothed_cone=False):
        if isinstance(problem, EquivalentProblem):
            raise ReferenceSolverError("optimisation: Clarabel stopped with status AlmostSolved; no reference answer")
        return solve(problem, refine, smoothed_cone)

    path = tmp_path / "grasp.json"
    sphere_1kg_4_contacts("cone").save(path)
    monkeypatch.setattr(reference, "reference_solve", almost_solved)
    assert main(["bom", str(path)]) == 2
    err = capsys.readouterr().err
    assert "no reliable optimum to scale the circuit by" in err and "AlmostSolved" in err, err
    assert "--friction-margin" in err  # what the designer can change


def test_the_circuit_commands_take_a_grasp_past_the_network_limit(tmp_path, monkeypatch, capsys):
    grasp = real_grasps(5, seed=12, friction="pyramid:20")[4]  # a box held by 7 fingers: 167 integrators
    assert grasp.state_size > 150  # the float network's limit for solve and simulate
    path = tmp_path / "grasp.json"
    grasp.save(path)

    def reached(problem, *args, **kwargs):  # the design itself takes 20 s here: stop where it would start
        raise ProblemError(f"reached the design of {problem.state_size} integrators")

    monkeypatch.setattr(components, "design", reached)
    for command in ("bom", "netlist", "tolerance"):
        assert main([command, str(path), "--out", "x.cir"] if command == "netlist" else [command, str(path)]) == 2
        assert "reached the design of 167 integrators" in capsys.readouterr().err


def test_netlist_run_says_when_ngspice_has_not_settled(tmp_path, capsys):
    path = tmp_path / "paper.json"
    paper_example().save(path)
    code = main(["netlist", str(path), "--form", "opamp", "--run", "--t-end", "0.02"])  # 20 RC: still moving
    out = capsys.readouterr().out
    assert code == 1 and "not settled: the forces still move" in out, out
    code = main(["netlist", str(path), "--form", "opamp", "--run"])
    out = capsys.readouterr().out
    assert code == 0 and "settling time to 0.001 of the final forces" in out, out


def test_each_opamp_has_its_own_gain():
    d = design(paper_example())
    one = opamp_nonideal(d, nominal_parts(d, opamp_gain=1e5))
    same = opamp_nonideal(d, nominal_parts(d, opamp_gain=np.full(d.opamp_count, 1e5)))
    for block in one:
        for name in ("gain_error", "offset", "leakage"):
            np.testing.assert_array_equal(getattr(same[block], name), getattr(one[block], name))
    gains = np.full(d.opamp_count, 1e5)
    gains[0] = 1e3  # x1's integrator: 100 times the leak, the other integrators as they were
    leak = opamp_nonideal(d, nominal_parts(d, opamp_gain=gains))["int_x"].leakage
    assert leak[0] == pytest.approx(100 * one["int_x"].leakage[0], rel=1e-6)
    np.testing.assert_array_equal(leak[1:], one["int_x"].leakage[1:])
    drawn = sample_parts(d, Tolerances(), 3, np.random.default_rng(0)).opamp_gain
    assert drawn.shape == (3, d.opamp_count) and len(np.unique(drawn)) == drawn.size


@pytest.mark.parametrize("friction, index", [("pyramid:20", 0), ("paraboloid", 20)])
def test_the_design_fits_the_optimum_it_must_settle_at_within_the_rails(friction, index):
    # on these slow networks 600 RC from zero leave the multipliers short of their optimum, which
    # lay 1.5 (pyramid, y) and 1.2 (paraboloid, y) times past the rails before the rail check
    # counted the optimum: the circuit then rested on its rails, away from the optimum
    d = design(real_grasps(50, seed=12, friction=friction)[index], Scaling(friction_margin=FRICTION_MARGIN))
    volts = d.state_scale() * np.abs(d.optimum_state)
    assert volts.max() <= components.HEADROOM * d.scaling.rail
    assert any(note.startswith("volts per newton") for note in d.notes)


def test_tolerance_exits_by_the_share_of_circuits_that_settle(tmp_path, capsys):
    # pyramid:20 real grasp #8: its network creeps (slowest mode about 1e-5 per RC), none of these
    # circuits settles within the Monte Carlo's 20,000 RC; exit 1 by default (at least 99 % must
    # settle), 0 when the designer accepts any share, 2 for a share outside [0, 1]
    path = tmp_path / "grasp.json"
    real_grasps(50, seed=12, friction="pyramid:20")[8].save(path)
    assert main(["tolerance", str(path), "--samples", "3", "--quiet"]) == 1
    assert (
        "100.00% of the circuits had not settled within 2e+04 RC (exit 1: --min-settled 0.99)"
        in capsys.readouterr().err
    )
    assert main(["tolerance", str(path), "--samples", "3", "--quiet", "--min-settled", "0"]) == 0
    assert "(exit 0: --min-settled 0)" in capsys.readouterr().err
    assert main(["tolerance", str(path), "--min-settled", "1.5"]) == 2
    assert "--min-settled" in capsys.readouterr().err


def test_netlist_run_lasts_as_long_as_the_python_model_of_its_circuit_needs(tmp_path, capsys):
    # paraboloid real grasp #1 of seed 12 (m = 4): its circuit needs about 980 RC, longer than the
    # 600 RC run, so one ngspice run of 1.5 times the model's settling time settles it
    grasp = real_grasps(2, seed=12)[1]
    d = design(grasp, Scaling(friction_margin=FRICTION_MARGIN))  # as the command builds it
    settled, settle_time = run_batch(d, nominal_parts(d).batch_of_one())[1:3]
    assert settled[0] and 600 < 1.5 * settle_time[0] < 4000
    path = tmp_path / "grasp.json"
    grasp.save(path)
    code = main(["netlist", str(path), "--run", "--out", str(tmp_path / "run.cir")])
    out = capsys.readouterr().out
    assert code == 0 and "ngspice again" not in out, out
    assert f"settles in {settle_time[0]:.0f} RC; ngspice runs {1.5 * np.ceil(settle_time[0]):g} RC" in out, out
    transient = next(line for line in (tmp_path / "run.cir").read_text().splitlines() if line.startswith(".tran"))
    assert float(transient.split()[2]) == pytest.approx(1.5 * np.ceil(settle_time[0]) / d.scaling.lam, rel=1e-6)


def test_a_cone_whose_offsets_stand_for_more_than_the_idle_share_is_widened_to_them_and_holds():
    # cone real grasp #19 (m = 4): its g processors' offsets stand for 0.57 N, 3.9 % of its force
    # scale. Capped at 2 %, the smoothing left an active contact near the cone's tip slipping in
    # 12 % of the circuits; widened to the offset, every settled circuit of 100 holds
    d = design(real_grasps(20, seed=12, friction="cone")[19], Scaling(friction_margin=FRICTION_MARGIN))
    assert components.smoothing_newtons(d) > 0.02 * d.grasp.force_scale  # the cap before
    assert any("the largest offset of a g processor" in note for note in d.notes)
    result = monte_carlo(d, Tolerances(), samples=100, seed=1)
    assert result.settled_share >= 0.99
    assert result.summary()["holding_share"] >= 0.99


def test_the_cone_smoothing_leaves_the_grasp_room_to_hold_its_load():
    # cone real grasp #38 (m = 5): its offsets (0.5 N, 3.1 % of its force scale) would need a
    # smoothing with which the grasp barely holds its load (it holds up to 3.2 %), so the design
    # narrows it until the grasp would hold with ROOM times it
    grasp = real_grasps(39, seed=12, friction="cone")[38]
    d = design(grasp, Scaling(friction_margin=FRICTION_MARGIN))
    share = components.smoothing_newtons(d) / d.grasp.force_scale
    assert any("keeps room to hold its load" in note for note in d.notes)
    margin = d.scaling.friction_margin
    assert components.holdable(components.circuit_problem_of(grasp, margin, Cone(components.ROOM * share)))
    wider = Cone(components.ROOM * share / components.SHRINK)  # the step before
    assert not components.holdable(components.circuit_problem_of(grasp, margin, wider))
