"""The load envelope: parsed from a problem file, carried by the problem, and asked which loads it holds."""

import json

import numpy as np
import pytest

from circuit.envelope import LoadEnvelope
from circuit.problem import ProblemError, paper_example, problem_from_dict


def paper_dict(**extra):
    return {**paper_example().to_dict(), **extra}


def test_bounds_and_wrench_lists_parse_and_round_trip():
    p = problem_from_dict(paper_dict(envelope={"max_force": 3.0, "max_torque": 0.2}))
    assert p.envelope == LoadEnvelope(3.0, 0.2)
    assert problem_from_dict(json.loads(json.dumps(p.to_dict()))).envelope == p.envelope
    listed = problem_from_dict(paper_dict(envelope={"wrenches": [[0, 0, 1, 0, 0, 0], [0, 3, 4, 0, 0.1, 0]]}))
    assert listed.envelope == LoadEnvelope(5.0, 0.1)
    assert listed.with_wrench([0, 0, 2, 0, 0, 0]).envelope == listed.envelope


def test_without_a_declaration_the_design_holds_its_own_wrench():
    p = paper_example()
    assert p.envelope is None
    assert p.design_envelope == LoadEnvelope(float(np.linalg.norm(p.wrench[:3])), 0.0)
    assert p.design_envelope.contains(p.wrench)
    assert not p.design_envelope.contains(p.wrench * 1.01)


def test_excess_measures_each_part_against_its_own_bound():
    e = LoadEnvelope(10.0, 0.5)
    assert e.excess([6, 8, 0, 0, 0, 0]) == pytest.approx(1.0)
    assert e.excess([0, 0, 1, 0.3, 0.4, 0]) == pytest.approx(1.0)
    assert e.excess([0, 0, 20, 0, 0, 0]) == pytest.approx(2.0)
    assert LoadEnvelope(1.0, 0.0).excess([0, 0, 0, 0, 0, 1e-9]) == np.inf


@pytest.mark.parametrize(
    "envelope, message",
    [
        ({"max_force": 1.0}, "envelope: expected exactly max_force and max_torque"),
        ({"max_force": -1.0, "max_torque": 0.1}, "envelope.max_force: must be a finite number >= 0"),
        ({"max_force": "1", "max_torque": 0.1}, "envelope.max_force: expected a number"),
        ({"max_force": 0, "max_torque": 0}, "envelope: max_force and max_torque are both 0"),
        ({"wrenches": [[0, 0, 1]]}, r"envelope.wrenches: expected a non-empty list of 6-vectors"),
        ({"wrenches": "all"}, "envelope.wrenches: expected a list"),
        ([1, 2], "envelope: expected an object"),
    ],
)
def test_a_malformed_envelope_is_refused_by_name(envelope, message):
    with pytest.raises(ProblemError, match=message):
        problem_from_dict(paper_dict(envelope=envelope))


def test_a_zero_load_without_an_envelope_is_refused_for_a_design():
    p = paper_example().with_wrench(np.zeros(6))
    with pytest.raises(ProblemError, match="^wrench: zero, and no envelope declared"):
        _ = p.design_envelope
    assert p.with_envelope(LoadEnvelope(1.0, 0.1)).design_envelope == LoadEnvelope(1.0, 0.1)


def test_a_malformed_envelope_is_an_input_error_of_the_product():
    from circuit.errors import GfonetError

    with pytest.raises(GfonetError):
        LoadEnvelope(-1.0, 0.0)


@pytest.mark.parametrize("friction", ["pyramid:20", "pyramid:4"])
def test_the_core_holds_the_load_its_default_envelope_is_made_of(friction):
    # the default envelope is the problem's own load, on its boundary: rounding the load to the
    # core's LSBs must not put it outside (it did for the paper's example at pyramid:20, by 0.47 LSB)
    from fixedpoint.core import FixedPointSolver

    problem = paper_example(friction)
    result = FixedPointSolver(problem, network="improved").solve()
    assert result.status == "converged", result.message
