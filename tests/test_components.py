"""Scaling to components: E-series values, the designed resistors counted by hand from G, the
op-amp circuit's finite-gain model against hand-derived leaks, the BOM, the rail check and the
refusal of choices that cannot work."""

import argparse
import csv
import io
import json

import numpy as np
import pytest

from circuit.friction import Cone
from circuit.hardware.built_circuit import BatchedCircuit
from circuit.hardware.components import (
    FRICTION_MARGIN,
    Scaling,
    bill_of_materials,
    bom_csv,
    bom_table,
    circuit_problem_of,
    count_comparison,
    design,
    e_series_round,
    nominal_parts,
    opamp_nonideal,
    processor_resistors,
    processor_scales,
    rail_check,
)
from circuit.hardware.tolerance import IDEAL_PARTS, sample_parts
from circuit.network import constraint_values, network_rhs
from circuit.problem import ProblemError, paper_example
from gfonet.hardware_cli import add_commands


def test_e_series_values_and_rounding():
    # values read off the standard tables
    assert e_series_round(1.02e3, "E96") == 1.02e3
    assert e_series_round(4.99e3, "E96") == 4.99e3
    assert e_series_round(97.6, "E96") == 97.6
    assert e_series_round(4.8e3, "E96") == 4.75e3  # 4.75 is 1.05 % below, 4.87 is 1.46 % above
    assert e_series_round(50e3, "E12") == 47e3  # 47k is 6 % below, 56k 12 % above
    assert e_series_round(3.0e-9, "E12") == pytest.approx(3.3e-9)  # 10 % below 3.3, 25 % above 2.7 in ratio
    assert e_series_round(9.9e3, "E24") == 10e3  # the next decade
    np.testing.assert_array_equal(e_series_round(np.array([100.0, 4.7e6]), "E12"), [100.0, 4.7e6])
    with pytest.raises(ProblemError, match="series"):
        e_series_round(1e3, "E7")
    with pytest.raises(ProblemError, match="value"):
        e_series_round(-1.0)


def test_unit_resistor_and_capacitor_give_the_time_constant():
    d = design(paper_example(), Scaling(lam=1000.0))
    assert d.scaling.lam * d.r0 * d.capacitor == pytest.approx(1.0, rel=1e-12)
    assert d.capacitor == pytest.approx(22e-9)  # the E12 value nearest R0 = 47 kOhm: 1/(1000 * 22 nF) = 45.5 kOhm
    d = design(paper_example(), Scaling(lam=250.0, capacitor=100e-9))
    assert d.r0 == pytest.approx(40e3)


def test_resistors_counted_by_hand_from_the_grasp_matrix():
    p = paper_example()
    d = design(p)
    G = p.G
    m = p.m
    nonzero_G = int(np.count_nonzero(np.abs(G) > 1e-12))
    # each x integrator: Q_ii, the grad_g processor and the non-zero column of G;
    # each z integrator: the non-zero row of G and f_ext; each y integrator: its clamp node
    integrator_inputs = 3 * m + 3 * m + nonzero_G + nonzero_G + 6 + p.n_g
    # inverters: x_j when some G_rj < 0 (weight -G_rj > 0), z_r when some G_rj > 0
    inverted = [f"x{j + 1}" for j in range(3 * m) if np.any(G[:, j] < -1e-12)]
    inverted += [f"z{r + 1}" for r in range(6) if np.any(G[r] > 1e-12)]
    assert d.inverted == inverted
    assert len(d.resistors) == integrator_inputs + 2 * len(inverted) + p.n_g  # and one Rs per clamp
    assert len(d.resistors) == 86 and len(inverted) == 11  # the paper's example, from the numbers above
    # R0 / |gain|: the connection weights' gains are Q's and G's entries, a clamp's Rs is R0 / 10
    # (R0 = 45 kOhm leaves it above R_MIN), every other input is unity (a = b = 1 V per unit here)
    for r in d.resistors:
        gain = 1.0
        if r.amp.kind == "clamp":
            gain = 10.0
        elif r.amp.kind == "int" and r.signal[0] in "xz":
            row, column = int(r.amp.node[1:]) - 1, int(r.signal[1:]) - 1  # int:x3 from 'z6': row 2, column 5
            kinds = r.amp.node[0] + r.signal[0]
            gain = p.Q[row, column] if kinds == "xx" else G[column, row] if kinds == "xz" else G[row, column]
        assert r.ohms == pytest.approx(d.r0 / abs(gain), rel=1e-12), r


def test_exact_parts_are_the_ideal_circuit_but_for_the_clamps_decay():
    p = paper_example()
    d = design(p)
    flaws = opamp_nonideal(d, nominal_parts(d))
    k = 1 / (1 + 0.1)  # the clamp's divider R0 / (R0 + Rs), Rs = R0 / 10
    for name, ni in flaws.items():
        for field, value in ni.departures().items():
            expected = k - 1 if (name, field) == ("clamp", "gain_error") else 0.0
            assert np.abs(value - expected).max() <= 4e-16, (name, field)
    exact = sample_parts(d, IDEAL_PARTS, 1, np.random.default_rng(0))  # a batch of one circuit of exact parts
    circuit = BatchedCircuit(p, opamp_nonideal(d, exact), np.inf)
    u = np.random.default_rng(0).normal(size=(20, p.state_size))
    rate, ideal = circuit.rhs(u), network_rhs(p, u)
    y_rows = slice(3 * p.m, 3 * p.m + p.n_g)
    keep = np.ones(p.state_size, dtype=bool)
    keep[y_rows] = False
    np.testing.assert_allclose(rate[:, keep], ideal[:, keep], rtol=0, atol=1e-14)
    # the y rows by hand: max(g, -k y), where Fig. 1's max(y + g, 0) - y is max(g, -y)
    g = constraint_values(p.constraints, u[:, : 3 * p.m])
    np.testing.assert_allclose(rate[:, y_rows], np.maximum(g, -k * u[:, y_rows]), rtol=0, atol=1e-14)


def test_finite_gain_leak_and_gain_error_by_hand():
    p = paper_example()
    d = design(p)
    A = 2e4
    flaws = opamp_nonideal(d, nominal_parts(d, opamp_gain=A))
    G = p.G
    # x integrator i: inputs Q_ii, grad_g and G'_i. (all |weight| as in G), so R0 * sum(1/R) = 2 + sum|G_ri|
    np.testing.assert_allclose(flaws["int_x"].leakage, (2 + np.abs(G).sum(axis=0)) / A, rtol=1e-12)
    np.testing.assert_allclose(flaws["int_z"].leakage, (np.abs(G).sum(axis=1) + 1) / A, rtol=1e-12)
    np.testing.assert_allclose(flaws["int_y"].leakage, 1 / A, rtol=1e-12)  # its one input, from the clamp
    np.testing.assert_allclose(flaws["int_x"].gain_error, A / (A + 1) - 1, rtol=0, atol=1e-15)
    # a weight through a unity inverter (noise gain 2) loses 2/A
    ge = flaws["G"].gain_error
    assert ge[0, 5] == pytest.approx(1 / (1 + 2 / A) - 1, rel=1e-12)  # G[0, 5] = -1: weight +1, x6 inverted
    assert ge[0, 0] == 0.0  # G[0, 0] = +1: weight -1, x1 directly


def test_offsets_follow_the_noise_gain():
    p = paper_example()
    d = design(p)
    parts = nominal_parts(d)
    parts.offset_integrator = np.full(p.state_size, 1e-4)
    flaws = opamp_nonideal(d, parts)
    # an integrator's offset reaches its input times R0 * sum(1/R); in newtons at 1 V/N
    np.testing.assert_allclose(flaws["int_z"].offset, 1e-4 * (np.abs(p.G).sum(axis=1) + 1), rtol=1e-12)


def test_processor_scale_factors_by_hand():
    p = paper_example()
    d = design(p, Scaling(volts_per_newton=2.0, volts_per_multiplier=0.5, multiplier_scale=10.0))
    scales = {(s.output, s.input): s.gain for s in processor_scales(d)}
    assert scales[("gn1", "(x1^2 + x2^2)/Vm")] == pytest.approx(-0.5 * 10 / 4)  # gn = -b g: -b Vm / a^2
    assert scales[("gn1", "x3")] == pytest.approx(0.6 * 0.5 / 2)  # mu b / a
    assert scales[("p1", "x1 y1/Vm")] == pytest.approx(2 * 10 / 0.5)  # 2 Vm / b
    assert scales[("p3", "y1")] == pytest.approx(-0.6 * 2 / 0.5)  # -mu a / b


def test_bom_counts_beside_the_papers():
    p = paper_example()
    d = design(p)
    lines = bill_of_materials(d)
    resistors = sum(l.quantity for l in lines if l.category == "resistor")
    assert resistors == len(d.resistors) + len(processor_resistors(d)) + 3 * p.m  # 3 processor stages per contact
    opamps = [l for l in lines if l.category == "op-amp"][0]
    assert f"{4 * p.m + 6} integrators" in opamps.role  # the paper's count, for one constraint per contact
    multipliers = [l for l in lines if l.category == "multiplier"][0]
    assert multipliers.quantity == 4 * p.m
    rows = list(csv.DictReader(io.StringIO(bom_csv(d))))
    assert sum(int(r["Quantity"]) for r in rows if r["Category"] == "resistor") == resistors
    counts = {item: (paper, ours) for item, paper, ours in count_comparison(d)}
    assert counts["integrators"] == ("4m+6 = 18", 18)
    assert counts["connection weights (resistors for Q, G, G')"][0] == "9m^2+12m = 117"
    assert "9m^2+12m = 117" in bom_table(d)
    # one diode per clamp; the rails by hand: 11 quad packages (44 amplifiers, 1.2 mA max each) and
    # 12 AD633s (6 mA max) draw 124.8 mA, times 1.25 for the resistors: 156 mA, a TMR 6 (200 mA)
    (diodes,) = [l for l in lines if l.category == "diode"]
    assert diodes.quantity == p.n_g
    (power,) = [l for l in lines if l.category == "power"]
    assert (power.part, power.quantity) == ("TMR 6-2423", 1) and "156 mA per rail" in power.role


def test_rail_check_of_the_static_load():
    p = paper_example()
    report = rail_check(design(p))
    assert report.ok
    # it settles at the optimum, so the x and z nodes reach at least the optimum's values (a = 1 V/N)
    from circuit.reference import reference_solve

    ref = reference_solve(p)
    assert report.peaks["x integrators"] >= np.abs(ref.x).max() - 1e-9
    assert report.peaks["z integrators"] >= np.abs(ref.state[12:]).max() - 1e-9
    # scaled up past the reported limit, a node is flagged
    too_big = design(p, Scaling(volts_per_newton=1.2 * report.best_volts_per_newton))
    flagged = rail_check(too_big)
    assert not flagged.ok and "too close to the rail" in flagged.text()


@pytest.mark.parametrize(
    "scaling, field",
    [
        (Scaling(rail=0.5, volts_per_newton=1.0), "volts_per_newton"),  # the load alone needs 0.988 V
        (Scaling(lam=1e6), "lam"),  # too fast for 1 MHz op-amps
        (Scaling(lam=1000.0, capacitor=1.0), "capacitor"),
        (Scaling(lam=0.001, capacitor=1e-6), "lam"),  # R0 = 1 GOhm
        (Scaling(volts_per_newton=-1.0), "volts_per_newton"),
    ],
)
def test_impossible_choices_are_refused(scaling, field):
    with pytest.raises(ProblemError, match=f"^{field}:"):
        design(paper_example(), scaling)


def test_a_weight_needing_an_impossible_resistor_is_refused_unless_not_strict():
    p = paper_example()
    # the designer's C of 110 pF puts R0 at 9.1 MOhm: the weights of 0.5 need 18 MOhm
    with pytest.raises(ProblemError, match="^weights: .* outside"):
        design(p, Scaling(capacitor=110e-12))
    assert design(p, Scaling(capacitor=110e-12), strict=False).notes


def run_cli(argv):
    parser = argparse.ArgumentParser(prog="gfonet")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.run(args)


def test_bom_command(tmp_path, capsys):
    path = tmp_path / "paper.json"
    paper_example().save(path)
    assert run_cli(["bom", str(path), "--csv", str(tmp_path / "bom.csv")]) == 0
    out = capsys.readouterr().out
    assert "4m+6 = 18" in out and "all nodes within the rails" in out
    assert (tmp_path / "bom.csv").read_text().startswith("Line,Quantity,Manufacturer,Manufacturer Part Number")
    with pytest.raises(ProblemError, match="^volts_per_newton:"):
        run_cli(["bom", str(path), "--rail", "0.1", "--volts-per-newton", "1"])


def test_netlist_command_writes_the_file(tmp_path, capsys):
    path = tmp_path / "paper.json"
    paper_example().save(path)
    out = tmp_path / "fig1.cir"
    assert run_cli(["netlist", str(path), "--form", "opamp", "--out", str(out)]) == 0
    assert "Xint_x1 0 n_x1 x1 opamp" in out.read_text()
    capsys.readouterr()
    assert run_cli(["netlist", str(path), "--run"]) == 0  # behavioural, in ngspice, no file kept
    printed = capsys.readouterr().out.splitlines()[-2].split()  # the forces, then their error
    from circuit.reference import reference_solve

    x = np.array([float(v) for v in printed])
    assert np.linalg.norm(x - reference_solve(circuit_problem_of(paper_example(), FRICTION_MARGIN)).x) <= 1e-6
    with pytest.raises(ProblemError, match="^lam:"):
        run_cli(["netlist", str(path), "--out", str(tmp_path / "other.cir"), "--lam", "-5"])


def test_tolerance_command(tmp_path, capsys):
    path = tmp_path / "paper.json"
    paper_example().save(path)
    png = tmp_path / "mc.png"
    code = run_cli(["tolerance", str(path), "--samples", "4", "--json", "--png", str(png)])
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert code == (0 if report["settled_share"] >= 0.99 else 1)
    assert report["samples"] == 4 and report["tolerances"]["resistor"] == 0.01
    assert "tolerance:" in captured.err  # progress on stderr
    assert png.read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ProblemError, match="^resistor:"):
        run_cli(["tolerance", str(path), "--samples", "2", "--resistor-tolerance", "-0.01", "--quiet"])


def test_the_cone_smoothing_is_widened_to_the_g_processors_offset_and_no_further():
    # the paper's weights: one network unit is 1 N, the g node has b = a volts per unit, and a g
    # processor's output is off by at most the trimmed AD633's 5 mV plus the clamp op-amp's 25 uV
    d = design(paper_example("cone"), Scaling(friction_margin=FRICTION_MARGIN), network="paper")
    eps = d.problem.friction.smoothing * d.problem.force_scale
    assert eps == pytest.approx((5e-3 + 25e-6) / d.volts_per_newton, rel=1e-12)
    assert any(note.startswith("cone smoothing") for note in d.notes)
    # a designer's wider smoothing is kept as it is; other friction models have none to widen
    wide = paper_example("cone").with_friction(Cone(0.05))
    kept = design(wide, Scaling(friction_margin=FRICTION_MARGIN), network="paper")
    assert kept.problem.friction.smoothing == 0.05
    assert not any(note.startswith("cone smoothing") for note in kept.notes)
    pyramid = design(paper_example("pyramid:20"), Scaling(friction_margin=FRICTION_MARGIN))
    assert not any(note.startswith("cone smoothing") for note in pyramid.notes)
