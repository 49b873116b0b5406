"""The C facts the Python side uses (friction-model codes, status codes, the overflow bound, the
cycle factor) come from one place, fixedpoint.core_facts, which reads them from the compiled core;
this test reads gfo.h's text itself, so that a change of the header that the Python side does not
follow fails here, and checks that no module writes the numbers down again."""

from __future__ import annotations

import re

from support import ROOT

from fixedpoint import constants, core_facts, model
from fixedpoint.binding import STATUS_NAMES

HEADER = (ROOT / "firmware_c" / "include" / "gfo.h").read_text()


def enum_value(name: str) -> int:
    match = re.search(rf"\b{name}\s*=\s*(-?\d+)", HEADER)
    assert match, f"{name} not in gfo.h"
    return int(match.group(1))


def test_the_facts_equal_the_header():
    assert core_facts.PARABOLOID == enum_value("GFO_PARABOLOID")
    assert core_facts.PYRAMID == enum_value("GFO_PYRAMID")
    assert core_facts.PARABOLOID_DUAL == enum_value("GFO_PARABOLOID_DUAL")
    assert core_facts.PARABOLOID_SCALES == int(re.search(r"#define GFO_PARABOLOID_SCALES (\d+)", HEADER).group(1))
    for name in ("CONVERGED", "MAX_STEPS", "SATURATED", "OUTSIDE_ENVELOPE"):
        assert getattr(core_facts, name) == enum_value(f"GFO_{name}")
    assert core_facts.CYCLE_FACTOR == int(re.search(r"#define GFO_CYCLE_FACTOR (\d+)", HEADER).group(1))
    assert core_facts.MOMENTUM_STEPS == int(re.search(r"#define GFO_MOMENTUM_STEPS (\d+)u", HEADER).group(1))
    clip = int(re.search(r"#define GFO_RESTART_CLIP \(\(int64_t\)1 << (\d+)\)", HEADER).group(1))
    assert core_facts.RESTART_CLIP == 2**clip
    shift = int(re.search(r"#define GFO_ACC_LIMIT \(\(int64_t\)1 << (\d+)\)", HEADER).group(1))
    assert core_facts.ACC_LIMIT == 2**shift
    statuses = re.search(r"typedef enum \{([^{}]*)\} gfo_status;", HEADER).group(1)
    assert len(STATUS_NAMES) == len(re.findall(r"\bGFO_\w+ = \d+", statuses))


def test_every_module_takes_them_from_core_facts():
    assert constants.PARABOLOID is core_facts.PARABOLOID and constants.ACC_LIMIT is core_facts.ACC_LIMIT
    assert model.SATURATED is core_facts.SATURATED and STATUS_NAMES is core_facts.STATUS_NAMES
    written_again = re.compile(r"^\s*(PARABOLOID|PYRAMID|ACC_LIMIT|CONVERGED|MAX_STEPS|SATURATED)\b[^=\n]*=(?!=)", re.M)
    for path in (ROOT / "fixedpoint").glob("*.py"):
        if path.name != "core_facts.py":
            assert not written_again.search(path.read_text()), f"{path.name} defines a C fact again"
