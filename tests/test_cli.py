"""The gfonet command: solve's table and JSON, exit codes, bad input."""

import argparse
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from support import PAPER_NORM, PAPER_T, ROOT

from circuit.problem import paper_example
from circuit.reference import reference_solve
from gfonet.api import fixed_outcome
from gfonet.cli import main


@pytest.fixture(scope="module")
def paper_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "paper.json"
    paper_example().save(path)
    return path


def run_json(capsys, *args):
    code = main(["solve", *map(str, args), "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)  # exactly one JSON object, nothing else on stdout


@pytest.mark.parametrize("method", ["network", "reference", "discrete"])
@pytest.mark.parametrize("friction", ["paraboloid", "cone"])
def test_solve_matches_the_hand_solution(capsys, paper_file, method, friction):
    code, report = run_json(capsys, paper_file, "--friction", friction, "--method", method)
    assert code == 0
    assert report["status"] == "solved"
    assert report["method"] == method and report["friction"] == friction
    tolerance = 1e-6 if friction == "paraboloid" else 1e-4
    assert report["force_norm"] == pytest.approx(PAPER_NORM[friction], rel=tolerance)
    assert report["residuals"]["equilibrium"] < 1e-8
    assert report["residuals"]["friction"] < 1e-8
    f1, f2, f3 = (np.array(f["local"]) for f in report["forces"])
    assert abs(f1[1]) == pytest.approx(PAPER_T, rel=tolerance) and abs(f3[1]) == pytest.approx(PAPER_T, rel=tolerance)
    assert np.linalg.norm(f2) < 1e-4 * PAPER_NORM[friction]
    # contact 1 presses along -y in the object frame (its inward normal)
    assert report["forces"][0]["object"][1] == pytest.approx(-f1[2], abs=1e-12)


def test_solve_pyramid_and_table(capsys, paper_file):
    code = main(["solve", str(paper_file), "--friction", "pyramid:20", "--method", "reference"])
    out = capsys.readouterr().out
    assert code == 0
    assert "status   solved" in out and "pyramid:20" in out
    assert len([line for line in out.splitlines() if line.strip().startswith(("1 ", "2 ", "3 "))]) == 3


def test_unresistible_load_exits_nonzero(capsys, tmp_path):
    path = tmp_path / "pull.json"
    path.write_text(
        json.dumps(
            {"contacts": [{"position": [0, 0, 0], "normal": [0, 0, 1], "mu": 0.5}], "wrench": [0, 0, 1, 0, 0, 0]}
        )
    )
    code, report = run_json(capsys, path, "--method", "reference")
    assert code == 1
    assert report["status"] == "cannot_hold"
    # one contact pushing along +z cannot oppose a load along +z: w is along +z
    w = np.array(report["certificate"]["direction"])
    assert w[2] > 0 and np.allclose(w[[0, 1, 3, 4, 5]], 0, atol=1e-6 * w[2])
    assert report["certificate"]["load_along"] > report["certificate"]["friction_bound"]


@pytest.mark.parametrize(
    "content, field",
    [
        ('{"contacts": [], "wrench": [0,0,0,0,0,0]}', "contacts"),
        (
            '{"contacts": [{"position": [0,0,0], "normal": [0,0,1], "mu": -1}], "wrench": [0,0,0,0,0,0]}',
            "contacts[0].mu",
        ),
        ("not json", "problem file"),
    ],
)
def test_bad_file_exits_2_with_the_field(capsys, tmp_path, content, field):
    path = tmp_path / "bad.json"
    path.write_text(content)
    assert main(["solve", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"error: {field}" in err


def test_bad_friction_override(capsys, paper_file):
    assert main(["solve", str(paper_file), "--friction", "pyramid:1"]) == 2
    assert "--friction" in capsys.readouterr().err


def test_example_prints_a_loadable_problem(capsys, tmp_path):
    assert main(["example"]) == 0
    path = tmp_path / "example.json"
    path.write_text(capsys.readouterr().out)
    code, report = run_json(capsys, path, "--method", "reference")
    assert code == 0 and report["force_norm"] == pytest.approx(PAPER_NORM["paraboloid"], rel=1e-6)


def test_circuit_prints_the_paper_counts(capsys):
    assert main(["circuit"]) == 0
    out = capsys.readouterr().out
    assert "4m+6 = 18" in out and "9m^2+12m = 117" in out
    assert "sum_z.in       6  <- -G.out -f_ext.out" in out


def test_hardware_commands_are_registered(capsys, paper_file):
    assert main(["bom", str(paper_file)]) == 0
    out = capsys.readouterr().out
    assert "paper 4m+6 = 18" in out and "built 18" in out


# --- the fixed-point core: solve --method fixed and codegen --------------------------------------

FIXED_FRICTIONS = ["paraboloid", "pyramid:20"]
FIRMWARE = ROOT / "firmware_c"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]


@pytest.mark.parametrize("friction", FIXED_FRICTIONS)
def test_solve_fixed_matches_the_reference(capsys, paper_file, friction):
    code, report = run_json(capsys, paper_file, "--friction", friction, "--method", "fixed", "--network", "tuned")
    assert code == 0 and report["status"] == "solved"
    assert report["format"] == "Q7.24" and report["saturations"] == 0 and report["steps"] > 0
    x_ref = reference_solve(paper_example(friction)).x
    x = np.concatenate([f["local"] for f in report["forces"]])
    assert np.linalg.norm(x - x_ref) <= 1e-6 * np.linalg.norm(x_ref)  # the error budget of Q7.24 (docs/fixedpoint.md)
    if friction == "paraboloid":
        assert report["force_norm"] == pytest.approx(PAPER_NORM["paraboloid"], rel=1e-6)


def test_solve_fixed_out_of_steps_exits_nonzero(capsys, paper_file):
    code, report = run_json(capsys, paper_file, "--method", "fixed", "--max-steps", "10")
    assert code == 1
    assert report["status"] == "not_settled" and report["steps"] == 10
    assert "max_steps" in report["message"]
    main(["solve", str(paper_file), "--method", "fixed", "--max-steps", "10"])
    assert "format Q7.24   steps 10   saturations 0" in capsys.readouterr().out


def test_fixed_outcome_reports_saturation():
    from fixedpoint.core import FixedPointSolver

    problem = paper_example()
    solver = FixedPointSolver(problem, u_star=reference_solve(problem).state)
    solver.set_wrench(12 * problem.wrench)  # representable, but its transient is not
    status, x, details = fixed_outcome(solver, solver.solve(2000))
    assert status == "saturated" and details["saturations"] > 0
    assert "not to be trusted" in details["message"] and x.shape == (9,)


def test_solve_fixed_refuses_the_cone(capsys, paper_file):
    assert main(["solve", str(paper_file), "--friction", "cone", "--method", "fixed"]) == 2
    assert "error: friction: the fixed-point core runs 'paraboloid' and 'pyramid:K'" in capsys.readouterr().err


def codegen(capsys, problem_file, out, *args):
    code = main(["codegen", str(problem_file), "--out", str(out), *map(str, args)])
    capsys.readouterr()
    return code


def compile_and_run(folder, frac_bits):
    compiler = shutil.which("gcc")
    assert compiler, "gcc is needed (Debian package gcc)"
    program = folder / "program"
    build = subprocess.run(
        [
            compiler,
            *STRICT,
            f"-DGFO_FRAC_BITS={frac_bits}",
            f"-I{FIRMWARE / 'include'}",
            str(folder / "main.c"),
            str(FIRMWARE / "src" / "gfo.c"),
            str(FIRMWARE / "src" / "gfo_messages.c"),
            "-o",
            str(program),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert build.returncode == 0 and not build.stderr, build.stderr
    run = subprocess.run([str(program)], capture_output=True, text=True, timeout=60)
    forces = re.findall(r"contact \d+: t1 (\S+)  t2 (\S+)  n (\S+) N", run.stdout)
    return run.returncode, run.stdout, np.array(forces, dtype=float).ravel()


@pytest.mark.parametrize(
    "friction, frac_bits, bound",
    [
        ("paraboloid", 24, 1e-6),
        ("pyramid:20", 24, 1e-6),  # the error budget of Q7.24 (docs/fixedpoint.md)
        ("paraboloid", 20, 16 * 2.0**-20),  # a coarser format: a few LSBs of relative error
    ],
)
def test_codegen_compiles_runs_and_matches_the_optimum(capsys, tmp_path, friction, frac_bits, bound):
    problem = paper_example(friction)
    problem_file = tmp_path / "problem.json"
    problem.save(problem_file)
    assert codegen(capsys, problem_file, tmp_path / "out", "--frac-bits", frac_bits, "--network", "tuned") == 0
    code, stdout, x = compile_and_run(tmp_path / "out", frac_bits)
    assert code == 0, stdout
    assert stdout.startswith("converged") and f"0 saturations (Q{31 - frac_bits}.{frac_bits})" in stdout
    x_ref = reference_solve(problem).x
    assert x.shape == x_ref.shape
    assert np.linalg.norm(x - x_ref) <= bound * np.linalg.norm(x_ref)


def test_codegen_is_reproducible_and_const(capsys, tmp_path, paper_file):
    first, second = tmp_path / "a", tmp_path / "b"
    assert codegen(capsys, paper_file, first) == 0
    assert codegen(capsys, paper_file, second) == 0
    names = sorted(p.name for p in first.iterdir())
    assert names == ["grasp_problem.h", "main.c"]
    for name in names:
        assert (first / name).read_bytes() == (second / name).read_bytes()
    header = (first / "grasp_problem.h").read_text()
    assert "static const gfo_problem grasp_problem" in header and "#if GFO_FRAC_BITS != 24" in header
    assert not re.search(r"20\d\d-\d\d-\d\d|\d\d:\d\d:\d\d", header + (first / "main.c").read_text())


def test_codegen_refuses_a_format_too_small_and_names_one_that_fits(capsys, tmp_path):
    problem_file = tmp_path / "pyramid.json"
    paper_example("pyramid:20").save(problem_file)
    assert main(["codegen", str(problem_file), "--out", str(tmp_path), "--frac-bits", "29"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gfonet: error: ")
    suggested = re.search(r"the whole problem fits Q\d+\.\d+ \(frac_bits=(\d+)\)", err)
    assert suggested, err
    assert codegen(capsys, problem_file, tmp_path / "fits", "--frac-bits", suggested.group(1)) == 0
    assert not (tmp_path / "main.c").exists()  # nothing written for the refused format


@pytest.mark.parametrize("args, field", [(["--name", "Bad-Name"], "name"), (["--frac-bits", "40"], "frac_bits")])
def test_codegen_bad_options(capsys, tmp_path, paper_file, args, field):
    assert main(["codegen", str(paper_file), "--out", str(tmp_path), *args]) == 2
    assert f"error: {field}" in capsys.readouterr().err


def test_a_reference_solver_failure_is_reported(capsys, paper_file, monkeypatch):
    import circuit.reference
    from circuit.reference import ReferenceSolverError

    def failing(problem):
        raise ReferenceSolverError("Clarabel: AlmostPrimalInfeasible")

    monkeypatch.setattr(circuit.reference, "reference_solve", failing)
    code, report = run_json(capsys, paper_file, "--method", "reference")
    assert code == 1
    assert report["status"] == "solver_failed" and "AlmostPrimalInfeasible" in report["message"]
    assert report["forces"] == []


# --- the error path, --version, help ---------------------------------------------------------------
def test_version(capsys):
    import gfonet

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.strip() == f"gfonet {gfonet.__version__}"


@pytest.mark.parametrize(
    "argv, field",
    [
        (["solve", "{missing}", "--json"], "problem file"),
        (["solve", "{paper}", "--lam", "-1", "--json"], "--lam"),
        (["solve", "{paper}", "--method", "magic", "--json"], "--method"),
        (["solve", "{paper}", "--max-steps", "1.5", "--json"], "--max-steps"),
        (["solve", "{paper}", "--friction", "pyramid:64", "--json"], "--friction"),
        (["solve", "--json"], "problem"),
        (["solve", "{paper}", "--bogus", "--json"], "command line"),
    ],
)
def test_every_refusal_is_one_line_exit_2_and_json_under_json(capsys, tmp_path, paper_file, argv, field):
    argv = [a.format(missing=tmp_path / "none.json", paper=paper_file) for a in argv]
    assert main(argv) == 2
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert report["status"] == "error" and report["error"]["field"] == field, report
    assert captured.err.count("\n") == 1 and captured.err.startswith("gfonet: error: ")


def test_every_option_has_help():
    from gfonet.cli import build_parser

    def parsers(parser):
        yield parser
        for action in parser._actions:
            for sub in (
                getattr(action, "choices", None).values() if isinstance(action, argparse._SubParsersAction) else ()
            ):
                yield from parsers(sub)

    missing = [
        f"{parser.prog} {action.dest}"
        for parser in parsers(build_parser())
        for action in parser._actions
        if not action.help and not isinstance(action, argparse._SubParsersAction)
    ]
    assert not missing, missing


def test_help_lists_the_limits_and_exit_statuses(capsys):
    from circuit import limits

    with pytest.raises(SystemExit):
        main(["solve", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "exit status: 0 solved, 1 not solved" in text and f"at most {limits.MAX_CONTACTS} contacts" in text


def test_strict_json_says_what_a_non_finite_number_is():
    from gfonet.cli import strict

    assert json.dumps(strict({"a": [np.inf, -np.inf, np.nan, np.float64(1.5)]}), allow_nan=False) == (
        '{"a": ["inf", "-inf", "nan", 1.5]}'
    )


def test_a_claimed_solution_that_fails_the_check_is_not_solved(capsys, paper_file, monkeypatch):
    import gfonet.api

    monkeypatch.setitem(gfonet.api._RUNNERS, "reference", lambda problem, options: ("solved", np.zeros(9), {}))
    code, report = run_json(capsys, paper_file, "--method", "reference")
    assert code == 1 and report["status"] == "check_failed" and "fails the check" in report["message"]


def test_non_finite_forces_are_never_solved(capsys, paper_file, monkeypatch):
    import gfonet.api

    forces = np.full(9, np.inf)
    monkeypatch.setitem(gfonet.api._RUNNERS, "reference", lambda problem, options: ("solved", forces, {}))
    code, report = run_json(capsys, paper_file, "--method", "reference")
    assert code == 1 and report["status"] == "check_failed" and report["forces"] == []


def test_codegen_of_a_load_that_cannot_be_held_exits_1(capsys, tmp_path):
    path = tmp_path / "pull.json"
    path.write_text(
        json.dumps(
            {"contacts": [{"position": [0, 0, 0], "normal": [0, 0, 1], "mu": 0.5}], "wrench": [0, 0, 1, 0, 0, 0]}
        )
    )
    assert main(["codegen", str(path), "--out", str(tmp_path / "code")]) == 1
    assert "cannot hold" in capsys.readouterr().err and not (tmp_path / "code").exists()


def test_a_long_network_run_reports_its_progress_on_stderr_only(capfd, paper_file, monkeypatch):
    import gfonet.cli

    monkeypatch.setattr(gfonet.cli, "PROGRESS_AFTER_S", 0.0)  # every run counts as long
    assert main(["solve", str(paper_file), "--json"]) == 0
    out, err = capfd.readouterr()
    assert json.loads(out)["status"] == "solved"  # stdout stays one JSON object
    lines = err.splitlines()
    assert lines and all(line.startswith("settling: ") and "residual" in line for line in lines)


def test_codegen_from_the_envelope_compiles_runs_and_converts_with_integers_only(capsys, tmp_path):
    from circuit.grasps import real_grasp
    from fixedpoint.codegen import integer_units
    from fixedpoint.scaling import design_for_format

    rng = np.random.default_rng(21)
    problem = real_grasp(rng, 4, "pyramid:20", "box")
    while not (reference_solve(problem).success and _designed(problem)):
        problem = real_grasp(rng, 4, "pyramid:20", "box")
    problem_file = tmp_path / "grasp.json"
    problem.save(problem_file)
    assert codegen(capsys, problem_file, tmp_path / "out", "--network", "improved") == 0
    header = (tmp_path / "out" / "grasp_problem.h").read_text()
    assert ".rail_y = grasp_rail_y" in header and ".envelope = grasp_envelope" in header
    code, stdout, x = compile_and_run(tmp_path / "out", 24)
    assert code == 0 and stdout.startswith("converged"), stdout
    x_ref = reference_solve(problem).x
    assert np.linalg.norm(x - x_ref) <= 1e-3 * np.linalg.norm(x_ref)  # the envelope setup's resolution
    # the integer conversion of the wrench in micro-units: within a few LSBs of the exact product
    # of the same micro-unit wrench (its own rounding to 1e-6 N m is worth tens of LSBs here)
    setup = design_for_format(problem, 24)
    micro = np.round(problem.wrench * 1e6).astype(np.int64)
    raw = integer_units(setup, 24).wrench_to_core(micro)
    want = setup.scaling.wrench(micro * 1e-6) * 2**24
    assert np.all(np.abs(raw - want) <= 6 + 1e-6 * np.abs(want))


def test_codegen_defaults_to_the_envelope_setup_with_momentum_and_falls_back_saying_why(capsys, tmp_path, paper_file):
    from circuit.grasps import real_grasp

    rng = np.random.default_rng(21)
    problem = real_grasp(rng, 4, "pyramid:20", "box")
    while not _designed(problem):
        problem = real_grasp(rng, 4, "pyramid:20", "box")
    problem_file = tmp_path / "grasp.json"
    problem.save(problem_file)
    assert main(["codegen", str(problem_file), "--out", str(tmp_path / "default")]) == 0
    assert "dual network with momentum" in capsys.readouterr().out
    header = (tmp_path / "default" / "grasp_problem.h").read_text()
    assert ".model = GFO_PYRAMID_DUAL" in header and ".momentum = 1" in header
    assert ".envelope = grasp_envelope" in header
    assert main(["codegen", str(problem_file), "--out", str(tmp_path / "plain"), "--no-momentum"]) == 0
    assert ".momentum" not in (tmp_path / "plain" / "grasp_problem.h").read_text()
    assert main(["codegen", str(problem_file), "--out", str(tmp_path / "improved"), "--network", "improved"]) == 0
    assert "improved network with momentum" in capsys.readouterr().out
    assert ".model = GFO_PYRAMID," in (tmp_path / "improved" / "grasp_problem.h").read_text()
    # the paper's paraboloid example: the core's paraboloid dual map runs only when asked for, and it
    # cannot hold every load of its default envelope: the tuned setup
    assert main(["codegen", str(paper_file), "--out", str(tmp_path / "paper")]) == 0
    out, err = capsys.readouterr()
    assert "paper network tuned at the optimum" in out
    assert "refused (the improved network's: envelope" in err  # the paraboloid's dual core: --network dual
    assert ".envelope" not in (tmp_path / "paper" / "grasp_problem.h").read_text()


def _designed(problem) -> bool:
    from circuit.preconditioning import design

    try:
        design(problem)
    except ValueError:
        return False
    return True


def test_the_table_says_which_network_ran(capsys, paper_file):
    # the paper's paraboloid example cannot hold every load of its default envelope: the fixed
    # method falls back to the tuned network; its pyramid:20 version runs the core's dual map
    assert main(["solve", str(paper_file), "--method", "fixed"]) == 0
    assert "network tuned\n" in capsys.readouterr().out
    assert main(["solve", str(paper_file), "--method", "fixed", "--friction", "pyramid:20"]) == 0
    assert "network dual, with momentum\n" in capsys.readouterr().out
