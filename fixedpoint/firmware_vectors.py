"""The built-in test problems of the target firmware, and what the firmware must print for them.

    PYTHONPATH=. python3 fixedpoint/firmware_vectors.py     # rewrites vectors.json and vectors.h

Each case is a physical grasp problem scaled into the core's format by ``fixedpoint.scaling`` and
quantised by ``fixedpoint.constants`` (raw Q-format integers, GFO_FRAC_BITS = 24), plus a schedule
of scaled wrenches. ``vectors.json`` holds the raw constants (the slow part: scaling solves each
problem with Clarabel); ``vectors.h`` is rendered from it alone, so it can be checked against it.
Neither file carries a timestamp.

The schedule the firmware (firmware.c) runs per case, from the cold start:

    set wrench row 0, run `first_steps` single steps;
    for each further row: set it, run `steps_per_row` single steps;     (a wrench update per tick)
    then one gfo_run(final_steps, final_tolerance) with the last row.

A single step is gfo_run(solver, 1, 0, &info). After every single step the firmware folds the
state u = (x, y, z) and the info (status, steps, saturations, last_residual) into a digest: 32-bit
FNV-1a over 32-bit words, h = (h ^ word) * 16777619 mod 2^32 from h = 2166136261, words taken
as unsigned two's complement. It prints, per case:

    case <name> m <m> facets <K>
    digest <steps hashed> <8 hex digits>
    final <status> <steps> <saturations> <last_residual>
    state <3m + n_g + 6 words, 8 hex digits each, two's complement>

``expected_output`` computes the same text from the bit-true model (``fixedpoint.model``), which
is how the tests check every target, every step.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from circuit.envelope import LoadEnvelope
from circuit.grasps import real_grasp, sphere_grasp
from circuit.problem import GraspProblem, ProblemError, paper_example, paper_wrench
from fixedpoint.codegen import c_array, c_problem
from fixedpoint.constants import FixedPointProblem, prepare, prepare_from_envelope
from fixedpoint.core import deadband
from fixedpoint.core_facts import PARABOLOID_DUAL, PYRAMID_DUAL
from fixedpoint.dual_model import DualBitTrueModel, DualFixedProblem
from fixedpoint.dual_setup import design_dual
from fixedpoint.envelope_units import NO_LIMITS, CoreLimits, envelope_bounds, rails_from_bounds
from fixedpoint.model import BitTrueModel
from fixedpoint.qformat import FormatError

ROOT = Path(__file__).resolve().parents[1]

TARGETS_DIR = ROOT / "firmware_c" / "targets"
JSON_PATH = TARGETS_DIR / "vectors.json"
HEADER_PATH = TARGETS_DIR / "vectors.h"
FRAC_BITS = 24
SEED = 20040601  # the generated grasps' random generator
FNV_OFFSET, FNV_PRIME = 2166136261, 16777619


@dataclass(frozen=True)
class Case:
    """One built-in test problem: raw constants and the schedule (see the module docstring)."""

    name: str
    description: str
    fixed: FixedPointProblem | DualFixedProblem
    rows: np.ndarray  # (T, 6) raw scaled wrenches
    first_steps: int
    steps_per_row: int
    final_steps: int
    final_tolerance: int
    force_unit: float  # the scaling's reference force s (N): physical force = s * raw * 2^-F (the
    length_unit: float  # largest per-contact unit for an envelope setup); its reference length L (m)
    limits: CoreLimits = NO_LIMITS  # rails and envelope (gfo_problem's rail_y, rail_z, envelope)


# ---- the problems ------------------------------------------------------------------------------


def sphere_grasp_with_objective(rng, contacts: int, friction: str, dense_objective: bool) -> GraspProblem:
    """The error study's seeded sphere grasp (``error_study.sphere_grasp``: fingertips on a 4 cm
    sphere, a 0.1 - 0.5 kg object); with ``dense_objective``, then an SPD Q with a linear term q
    drawn after it (they exercise the core's dense-Q path)."""
    problem = sphere_grasp(rng, contacts, friction)
    if not dense_objective:
        return problem
    n = 3 * contacts
    a = rng.normal(size=(n, n))
    return dataclasses.replace(problem, Q=np.eye(n) + 0.3 * a @ a.T / n, q=rng.uniform(-0.2, 0.2, size=n))


def resistible_sphere_grasp(rng, contacts, friction, dense_objective):
    """The first seeded draw whose optimum exists (Clarabel says the grasp resists its load).
    Returns the problem and its optimum as a state (x, y, z)."""
    from circuit.reference import reference_solve  # the `reference` extra (Clarabel)

    while True:
        problem = sphere_grasp_with_objective(rng, contacts, friction, dense_objective)
        solution = reference_solve(problem)
        if solution.success:
            return problem, solution.state


def _case(
    name,
    description,
    physical,
    physical_rows,
    u_star=None,
    *,
    first_steps,
    steps_per_row=0,
    final_steps,
    final_tolerance,
    row_factor=1.0,
    with_limits=False,
):
    setup, fixed = prepare(physical, FRAC_BITS, u_star)
    rows = fixed.format.quantise(row_factor * setup.scaling.wrench(np.atleast_2d(physical_rows)), "wrench")
    limits = design_limits(physical, setup, fixed) if with_limits else NO_LIMITS
    return Case(
        name,
        description,
        fixed,
        rows,
        first_steps,
        steps_per_row,
        final_steps,
        final_tolerance,
        setup.scaling.force,
        setup.scaling.length,
        limits,
    )


def _momentum_case(rng) -> Case:
    """A seeded 4-contact pyramid:8 grasp set up from its envelope with the core's momentum: the
    design load, 3 times it, the design load again, then a run to the convergence test."""
    while True:
        physical = real_grasp(rng, 4, "pyramid:8", "sphere")
        try:
            setup, fixed = prepare_from_envelope(physical, FRAC_BITS, "improved", momentum=True)
        except (FormatError, ProblemError):
            continue
        break
    rows = fixed.format.quantise(
        setup.scaling.wrench(np.stack([physical.wrench, 3 * physical.wrench, physical.wrench]))
    )
    return Case(
        "grasp4_momentum",
        "a seeded 4-contact pyramid:8 grasp with momentum, rails and an envelope (envelope setup): the "
        "design load, 3 times it, then the design load again",
        fixed,
        rows,
        400,
        300,
        3000,
        deadband(fixed),
        float(np.max(np.abs(setup.scaling.forces(np.ones(3 * fixed.m))))),  # the largest contact unit
        physical.length_scale,
        setup.limits,
    )


def _dual_case(rng, friction: str, name: str, what: str) -> Case:
    """A seeded 4-contact grasp on the core's dual map with momentum, set up from its envelope (the
    first draw the setup holds; rail_z and the envelope test): the design load, 3 times it, the
    design load again, then a run to the convergence test. ``what`` says which map, for the text."""
    while True:
        physical = real_grasp(rng, 4, friction, "box")
        try:
            setup = design_dual(physical, FRAC_BITS, momentum=True)
        except (FormatError, ProblemError):
            continue
        break
    fixed = setup.fixed
    rows = fixed.format.quantise(
        setup.scaling.wrench(np.stack([physical.wrench, 3 * physical.wrench, physical.wrench]))
    )
    return Case(
        name,
        f"a seeded 4-contact {friction} grasp on {what} with momentum, rail_z and an envelope (envelope "
        "setup): the design load, 3 times it, then the design load again",
        fixed,
        rows,
        60,
        40,
        3000,
        deadband(fixed),
        setup.scaling.force,
        setup.scaling.length,
        setup.limits,
    )


def design_limits(physical: GraspProblem, setup, fixed: FixedPointProblem) -> CoreLimits:
    """Rails at twice the design load's largest multiplier and |z|, and an envelope of twice the
    design load's force and torque: a test case's limits (the rails' rule is the scaling's)."""
    n, n_g, u = 3 * fixed.m, fixed.n_g, setup.u_star
    rail_y, rail_z = rails_from_bounds(2 * u[n : n + n_g].max(), 2 * np.abs(u[n + n_g :]).max(), fixed.format, n_g)
    envelope = LoadEnvelope(
        2 * float(np.linalg.norm(physical.wrench[:3])), 2 * float(np.linalg.norm(physical.wrench[3:]))
    )
    return CoreLimits(
        rail_y, rail_z, envelope_bounds(envelope, setup.scaling.force, setup.scaling.length, fixed.format)
    )


def build_cases() -> list[Case]:
    """All cases, from the physical problems (deterministic: seeded, no timestamps)."""
    rng = np.random.default_rng(SEED)
    track_rows = 96
    thetas = 2 * np.pi * np.arange(track_rows) / (track_rows - 1)
    paper = paper_example("paraboloid")
    cases = [
        _case(
            "paper_cold",
            "the paper's example (paraboloid, theta = 0) from the cold start",
            paper,
            paper_wrench(0.0),
            first_steps=200,
            final_steps=1000,
            final_tolerance=0,
        ),
        _case(
            "paper_track",
            "the paper's trajectory: theta from 0 to 2 pi, a wrench update every tick",
            paper,
            np.array([paper_wrench(t) for t in thetas]),
            first_steps=200,
            steps_per_row=8,
            final_steps=500,
            final_tolerance=16,
        ),
        _case(
            "paper_pyramid8",
            "the paper's example on the 8-facet pyramid",
            paper_example("pyramid:8"),
            paper_wrench(0.0),
            first_steps=40,
            final_steps=3000,
            final_tolerance=16,
        ),
        _case(
            "paper_saturating",
            "the paper's example under 16 times its load: the core must clip and say so",
            paper,
            paper_wrench(0.0),
            first_steps=60,
            final_steps=100,
            final_tolerance=0,
            row_factor=16.0,
        ),
    ]
    for name, contacts, friction, dense in (
        ("grasp4_dense", 4, "paraboloid", True),
        ("grasp5_pyramid6", 5, "pyramid:6", True),
        ("grasp10", 10, "paraboloid", False),
    ):
        physical, u_star = resistible_sphere_grasp(rng, contacts, friction, dense)
        cases.append(
            _case(
                name,
                f"a seeded grasp: {contacts} contacts on a sphere, {friction}"
                f"{', dense Q and q' if dense else ', Q = I'}",
                physical,
                physical.wrench,
                u_star,
                first_steps=40,
                final_steps=3000,
                final_tolerance=16,
            )
        )
    physical, u_star = resistible_sphere_grasp(rng, 4, "paraboloid", False)
    cases.append(
        _case(
            "grasp4_rails",
            "a seeded 4-contact grasp with rails and an envelope: the design load, 4 times it (outside the "
            "envelope, held by the rails), then the design load again (back by itself, no reset)",
            physical,
            np.stack([physical.wrench, 4 * physical.wrench, physical.wrench]),
            u_star,
            first_steps=300,
            steps_per_row=400,
            final_steps=3000,
            final_tolerance=16,
            with_limits=True,
        )
    )
    cases.append(_momentum_case(np.random.default_rng(SEED + 1)))  # its own draws: the others stay as they were
    cases.append(_dual_case(np.random.default_rng(SEED + 2), "pyramid:8", "grasp4_dual", "the dual map"))
    cases.append(
        _dual_case(np.random.default_rng(SEED + 3), "paraboloid", "grasp4_paraboloid_dual", "the paraboloid's dual map")
    )
    return cases


# ---- storage -----------------------------------------------------------------------------------

_ARRAYS = ("Q", "q", "G", "mu", "facet_cos", "facet_sin", "step_x", "step_y", "step_z")
# the dual map's raw constants (DualFixedProblem's arrays, by field)
_DUAL_ARRAYS = tuple(
    name for name in DualFixedProblem.__dataclass_fields__ if name not in ("frac_bits", "facets", "momentum")
)


_PARABOLOID_DUAL_ARRAYS = ("weight", "whiten", "mu")  # the pyramid's arrays are empty


def _array_names(model: int) -> tuple[str, ...]:
    return {PYRAMID_DUAL: _DUAL_ARRAYS, PARABOLOID_DUAL: _PARABOLOID_DUAL_ARRAYS}.get(model, _ARRAYS)


def save_cases(cases, path=JSON_PATH) -> None:
    data = [
        {
            "name": c.name,
            "description": c.description,
            "frac_bits": c.fixed.frac_bits,
            "model": c.fixed.model,
            "facets": c.fixed.facets,
            **{k: np.asarray(getattr(c.fixed, k)).tolist() for k in _array_names(c.fixed.model)},
            "momentum": c.fixed.momentum,
            "rows": c.rows.tolist(),
            "first_steps": c.first_steps,
            "steps_per_row": c.steps_per_row,
            "final_steps": c.final_steps,
            "final_tolerance": c.final_tolerance,
            "force_unit": c.force_unit,
            "length_unit": c.length_unit,
            **{k: None if v is None else v.tolist() for k, v in vars(c.limits).items()},
        }
        for c in cases
    ]
    Path(path).write_text(json.dumps(data, indent=1) + "\n")


def load_cases(path=JSON_PATH) -> list[Case]:
    cases = []
    for d in json.loads(Path(path).read_text()):
        arrays: dict[str, Any] = {k: np.asarray(d[k], dtype=np.int64) for k in _array_names(d["model"])}
        momentum = bool(d.get("momentum", False))
        fixed: FixedPointProblem | DualFixedProblem
        if d["model"] in (PYRAMID_DUAL, PARABOLOID_DUAL):
            fixed = DualFixedProblem(d["frac_bits"], d["facets"], **arrays, momentum=momentum)
        else:
            fixed = FixedPointProblem(d["frac_bits"], d["model"], d["facets"], **arrays, momentum=momentum)
        cases.append(
            Case(
                d["name"],
                d["description"],
                fixed,
                np.asarray(d["rows"], dtype=np.int64).reshape(-1, 6),
                d["first_steps"],
                d["steps_per_row"],
                d["final_steps"],
                d["final_tolerance"],
                d["force_unit"],
                d["length_unit"],
                CoreLimits(**{k: d.get(k) for k in ("rail_y", "rail_z", "envelope")}),
            )
        )
    return cases


# ---- the C header ------------------------------------------------------------------------------


def render_header(cases) -> str:
    """vectors.h from the cases (a pure function of them: same cases, same text)."""
    out = [
        "/* Built-in test problems of the target firmware. Generated by fixedpoint/firmware_vectors.py from",
        " * vectors.json: do not edit (run the script instead). */",
        "#ifndef GFO_FW_VECTORS_H",
        "#define GFO_FW_VECTORS_H",
        "",
        '#include "fw_case.h"',
        "",
        f"#if GFO_FRAC_BITS != {FRAC_BITS}",
        f'#error "the vectors are in Q{31 - FRAC_BITS}.{FRAC_BITS}"',
        "#endif",
        f"#if GFO_MAX_CONTACTS < {max(c.fixed.m for c in cases)} || "
        f"GFO_MAX_FACETS < {max(c.fixed.facets for c in cases)}",
        '#error "GFO_MAX_CONTACTS or GFO_MAX_FACETS too small for the vectors"',
        "#endif",
        "",
    ]
    for i, c in enumerate(cases):
        out.append(f"/* {c.name}: {c.description} */")
        out.append(c_array(f"fw_case{i}_rows", c.rows))
        out += c_problem(f"fw_case{i}", c.fixed, c.limits)
    out.append(f"#define FW_CASE_COUNT {len(cases)}")
    out.append("static const fw_case fw_cases[FW_CASE_COUNT] = {")
    for i, c in enumerate(cases):
        out.append(
            f'    {{"{c.name}", &fw_case{i}_problem, fw_case{i}_rows, {len(c.rows)}, {c.first_steps}, '
            f"{c.steps_per_row}, {c.final_steps}, {c.final_tolerance}}},"
        )  # fw_case.h's order
    out += ["};", "", "#endif /* GFO_FW_VECTORS_H */", ""]
    return "\n".join(out)


# ---- what the firmware must print ----------------------------------------------------------------


def fold(digest: int, words) -> int:
    """The firmware's digest: FNV-1a over 32-bit words (two's complement)."""
    for w in words:
        digest = ((digest ^ (int(w) & 0xFFFFFFFF)) * FNV_PRIME) & 0xFFFFFFFF
    return digest


def _hex_words(words) -> str:
    return " ".join(f"{int(w) & 0xFFFFFFFF:08x}" for w in words)


def _info_words(info) -> list[int]:
    """The run's outcome in gfo_info's field order: status, steps, saturations, last residual."""
    return [int(getattr(info, f.name)[0]) for f in dataclasses.fields(info)]


def expected_case(case: Case) -> str:
    """The firmware's lines for one case, from the bit-true model."""
    model = (
        DualBitTrueModel(case.fixed, case.limits)
        if isinstance(case.fixed, DualFixedProblem)
        else BitTrueModel(case.fixed, case.limits)
    )
    digest, hashed = FNV_OFFSET, 0
    for row_index, row in enumerate(case.rows):
        model.set_wrench(row)
        for _ in range(case.first_steps if row_index == 0 else case.steps_per_row):
            info = model.run(1, 0)
            words = list(model.state[0]) + _info_words(info)
            digest = fold(digest, words)
            hashed += 1
    info = model.run(case.final_steps, case.final_tolerance)
    return (
        "\n".join(
            [
                f"case {case.name} m {case.fixed.m} facets {case.fixed.facets}",
                f"digest {hashed} {digest:08x}",
                f"final {' '.join(str(w) for w in _info_words(info))}",
                f"state {_hex_words(model.state[0])}",
            ]
        )
        + "\n"
    )


def expected_output(cases) -> str:
    """Everything the firmware prints between its first and last line."""
    return "".join(expected_case(c) for c in cases)


def main() -> None:
    cases = build_cases()
    save_cases(cases)
    HEADER_PATH.write_text(render_header(load_cases()))
    print(
        f"wrote {JSON_PATH.relative_to(ROOT)} and {HEADER_PATH.relative_to(ROOT)}: "
        + ", ".join(f"{c.name} (m = {c.fixed.m})" for c in cases)
    )


if __name__ == "__main__":
    main()
