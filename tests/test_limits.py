"""The limits of circuit.limits, enforced before any work, and the API's argument checks: every
refusal is a GfonetError (a ValueError or TypeError) whose field starts its message."""

import json
import math
import os
import time

import numpy as np
import pytest

from circuit import limits
from circuit.discrete import DiscreteScheme, run_discrete
from circuit.errors import GfonetError, InputError, InputTypeError
from circuit.problem import Contact, GraspProblem, ProblemError, load_problem, paper_example, problem_from_dict
from circuit.simulate import settle
from circuit.testing import check_optimality
from gfonet import solve

PAPER = paper_example().to_dict()


def refused(call, field, kind=GfonetError):
    with pytest.raises(kind) as info:
        call()
    assert info.value.field == field and str(info.value).startswith(f"{field}:"), str(info.value)
    return str(info.value)


def with_change(**top):
    return {**json.loads(json.dumps(PAPER)), **top}


def test_one_error_type_for_bad_input():
    assert issubclass(ProblemError, InputError) and issubclass(InputError, ValueError)
    assert issubclass(InputTypeError, TypeError) and issubclass(InputTypeError, GfonetError)
    import gfonet

    assert gfonet.GfonetError is GfonetError


@pytest.mark.parametrize(
    "text, message",
    [
        (b"\xff\xfe{}", "not UTF-8"),
        (b"[" * 1000 + b"]" * 1000, "nested deeper"),
        (b'{"a":' * 40 + b"1" + b"}" * 40, "nested deeper"),
        (('{"contacts": [], "wrench": [' + "9" * 400 + ", 0, 0, 0, 0, 0]}").encode(), "number written in 400"),
        (b'{"wrench": ' + b"7" * 5000 + b"}", "number written in 5000"),
        (b" " * (limits.MAX_FILE_BYTES + 1), "larger than the limit"),
    ],
)
def test_bad_files_are_refused_before_parsing(tmp_path, text, message):
    path = tmp_path / "p.json"
    path.write_bytes(text)
    assert message in refused(lambda: load_problem(path), "problem file")


def test_strings_inside_json_do_not_count_as_depth_or_numbers(tmp_path):
    d = with_change()
    d["contacts"][0]["mu"] = 0.6
    text = json.dumps(d).replace('"friction": "paraboloid"', '"friction": "paraboloid"')
    path = tmp_path / "p.json"
    path.write_text(text[:-1] + ', "envelope": {"max_force": 2, "max_torque": 1}}')
    assert load_problem(path).envelope.max_force == 2


def test_non_regular_files_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)  # nobody writes it: an open for reading would block
    start = time.perf_counter()
    assert "not a regular file" in refused(lambda: load_problem(fifo), "problem file")
    assert "not a regular file" in refused(lambda: load_problem("/dev/zero"), "problem file")
    assert "not a regular file" in refused(lambda: load_problem(tmp_path), "problem file")
    link = tmp_path / "link.json"
    link.symlink_to(fifo)
    assert "not a regular file" in refused(lambda: load_problem(link), "problem file")
    assert time.perf_counter() - start < 5


def _ring(m, friction="paraboloid"):
    a = np.linspace(0, 2 * math.pi, m, endpoint=False)
    contacts = [
        {"position": [math.cos(t), math.sin(t), 0], "normal": [-math.cos(t), -math.sin(t), 0], "mu": 0.5} for t in a
    ]
    return {"contacts": contacts, "wrench": [0, 0, 1, 0, 0, 0], "friction": friction}


@pytest.mark.parametrize(
    "d, field, words",
    [
        (_ring(31), "contacts", "31 contacts exceed the limit of 30"),
        (_ring(3, "pyramid:33"), "friction", "33 facets exceed the limit of 32"),
        (_ring(3, "pyramid:1000000"), "friction", "1000000 facets"),
        (_ring(3, "pyramid:" + "9" * 5000), "friction", "5008-character"),
        (with_change(wrench=[0, 0, 1e-300, 0, 0, 0]), "wrench", "below the smallest load"),
        (with_change(wrench=[0, 0, 1e-308, 0, 0, 0]), "wrench", "below the smallest load"),
        (with_change(wrench=[0, 0, -1e308, 0, 0, 0]), "wrench", "exceeds the limit"),
        (with_change(wrench=[0, 0, 0, 0, 0, 1e7]), "wrench", "exceeds the limit"),
        (with_change(wrench=[10**400, 0, 0, 0, 0, 0]), "wrench", "too large"),
        (with_change(Q="eye"), "Q", "got str"),
        (with_change(Q={"a": 1}), "Q", "got dict"),
        (with_change(Q=np.diag([1.0] * 8 + [1e-9]).tolist()), "Q", "condition number"),
        (with_change(Q=(1e13 * np.eye(9)).tolist()), "Q", "exceeds the limit"),
        (with_change(q=[1e308] * 9), "q", "exceeds the limit"),
        (with_change(envelope={"max_force": 1e300, "max_torque": 1}), "envelope.max_force", "exceeds"),
    ],
)
def test_limits_of_the_problem(d, field, words):
    assert words in refused(lambda: problem_from_dict(d), field)


@pytest.mark.parametrize(
    "mu, field, kind",
    [
        (1e300, "contact.mu", InputError),
        (1e-9, "contact.mu", InputError),
        ("0.5", "contact.mu", InputTypeError),
        (0.5 + 0j, "contact.mu", InputTypeError),
        (True, "contact.mu", InputTypeError),
        (10**400, "contact.mu", InputError),
    ],
)
def test_contact_make_refuses_without_coercion(mu, field, kind):
    refused(lambda: Contact.make([0, 0, 0], [0, 0, 1], mu), field, kind)


def test_contact_make_refuses_complex_or_text_vectors():
    refused(lambda: Contact.make([0, 0, 1j], [0, 0, 1], 0.5), "contact.position", InputTypeError)
    refused(lambda: Contact.make(["0", "0", "1"], [0, 0, 1], 0.5), "contact.position", InputTypeError)
    refused(lambda: Contact.make([0, 0, 0], "up", 0.5), "contact.normal", InputTypeError)
    refused(lambda: Contact.make([2e4, 0, 0], [0, 0, 1], 0.5), "contact.position")


def test_grasp_problem_takes_any_iterable_of_contacts_and_refuses_the_rest():
    p = paper_example()
    again = GraspProblem((c for c in p.contacts), p.wrench)  # a generator is consumed once
    np.testing.assert_array_equal(again.G, p.G)
    assert isinstance(again.contacts, tuple)
    refused(lambda: GraspProblem(None, p.wrench), "contacts", InputTypeError)
    refused(lambda: GraspProblem("abc", p.wrench), "contacts", InputTypeError)
    refused(lambda: GraspProblem([p.contacts[0], "x"], p.wrench), "contacts[1]", InputTypeError)
    refused(lambda: GraspProblem(p.contacts, p.wrench, Q=np.eye(9) * (1 + 1j)), "Q", InputTypeError)


def test_solve_validates_its_arguments():
    p = paper_example()
    refused(lambda: solve(None), "problem", InputTypeError)
    refused(lambda: solve(p.to_dict()), "problem", InputTypeError)
    refused(lambda: solve(p, method="magic"), "method")
    refused(lambda: solve(p, lam="1"), "lam", InputTypeError)
    refused(lambda: solve(p, lam=-1.0), "lam")
    refused(lambda: solve(p, lam=float("nan")), "lam")
    refused(lambda: solve(p, method="fixed", max_steps=1.5), "max_steps", InputTypeError)
    refused(lambda: solve(p, method="fixed", max_steps=0), "max_steps")
    refused(lambda: solve(p, friction="pyramid:64"), "friction")


def test_simulation_entry_points_refuse_bad_tolerances_at_once():
    p = paper_example()
    start = time.perf_counter()
    for tol in (-1, 0, float("nan"), "1e-9", 1j):
        with pytest.raises(GfonetError, match="^tol:"):
            settle(p, tol=tol)
        with pytest.raises(GfonetError, match="^tol:"):
            run_discrete(p, DiscreteScheme(0.1, 0.5, 0.5), tol=tol)
        with pytest.raises(GfonetError, match="^tol:"):
            check_optimality(p, np.zeros(9), tol=tol)
    assert time.perf_counter() - start < 2  # refused, not run until the time is up
    refused(lambda: run_discrete(p, DiscreteScheme(0.1, 0.5, 0.5), max_steps=1.5), "max_steps", InputTypeError)
    refused(lambda: settle(None), "problem", InputTypeError)
    refused(lambda: check_optimality(p, np.zeros(9) + 1j), "x", InputTypeError)
    refused(lambda: check_optimality(p, np.zeros(9), tol=True), "tol", InputTypeError)


def test_the_fixed_point_solver_names_the_core_limits():
    from fixedpoint.binding import MAX_CONTACTS
    from fixedpoint.core import FixedPointSolver

    refused(lambda: FixedPointSolver(None), "problem", InputTypeError)
    assert limits.MAX_CONTACTS <= MAX_CONTACTS  # every problem the model takes fits the core


def test_the_network_refuses_what_it_cannot_finish():
    d = _ring(8, "pyramid:20")  # 3 x 8 + 160 + 6 = 190 integrators
    problem = problem_from_dict(d)
    primal = lambda: solve(problem, method="network", network="improved")  # noqa: E731
    assert "at most 150 integrators" in refused(primal, "method")
    assert solve(problem, method="network").status == "solved"  # the dual network: six integrators
    sticky = problem_from_dict({**_ring(3), "contacts": [{**c, "mu": 100.0} for c in _ring(3)["contacts"]]})
    assert "mu in [0.01, 10]" in refused(lambda: solve(sticky, method="network"), "method")
    assert "mu in [0.01, 10]" in refused(lambda: solve(sticky, method="discrete"), "method")
    assert solve(sticky, method="reference").status == "solved"
    assert solve(problem, method="reference").status == "solved"
