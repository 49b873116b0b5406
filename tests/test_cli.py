"""The gfonet command: solve's table and JSON, exit codes, bad input."""

import json

import numpy as np
import pytest

from circuit.cli import main
from circuit.problem import paper_example

# The paper's example at theta = 0, solved by hand: by symmetry contacts 1 and 3 each carry half the
# load 0.988 N as tangential force t = 0.494 N along z, contact 2 carries nothing, and the smallest
# normal force that friction allows is n = t^2 / mu (paraboloid) or n = t / mu (Coulomb cone).
T, MU = 0.494, 0.6
HAND_NORM = {"paraboloid": np.sqrt(2 * (T**2 + (T**2 / MU) ** 2)), "cone": np.sqrt(2 * (T**2 + (T / MU) ** 2))}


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
    assert report["force_norm"] == pytest.approx(HAND_NORM[friction], rel=tolerance)
    assert report["residuals"]["equilibrium"] < 1e-8
    assert report["residuals"]["friction"] < 1e-8
    f1, f2, f3 = (np.array(f["local"]) for f in report["forces"])
    assert abs(f1[1]) == pytest.approx(T, rel=tolerance) and abs(f3[1]) == pytest.approx(T, rel=tolerance)
    assert np.linalg.norm(f2) < 1e-4 * HAND_NORM[friction]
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
    path.write_text(json.dumps({"contacts": [{"position": [0, 0, 0], "normal": [0, 0, 1], "mu": 0.5}],
                                "wrench": [0, 0, 1, 0, 0, 0]}))
    code, report = run_json(capsys, path, "--method", "reference")
    assert code == 1
    assert report["status"] == "infeasible"


@pytest.mark.parametrize("content, field", [
    ('{"contacts": [], "wrench": [0,0,0,0,0,0]}', "contacts"),
    ('{"contacts": [{"position": [0,0,0], "normal": [0,0,1], "mu": -1}], "wrench": [0,0,0,0,0,0]}',
     "contacts[0].mu"),
    ("not json", "problem file"),
])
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
    assert code == 0 and report["force_norm"] == pytest.approx(HAND_NORM["paraboloid"], rel=1e-6)


def test_circuit_prints_the_paper_counts(capsys):
    assert main(["circuit"]) == 0
    out = capsys.readouterr().out
    assert "4m+6 = 18" in out and "9m^2+12m = 117" in out
    assert "sum_z.in       6  <- -G.out -f_ext.out" in out


def test_hardware_commands_are_registered(capsys, paper_file):
    assert main(["bom", str(paper_file)]) == 0
    out = capsys.readouterr().out
    assert "paper 4m+6 = 18" in out and "built 18" in out
