"""C code generation for firmware users: a physical problem as a header of ``const`` data for the
core, and a minimal example program (``gfonet codegen``).

``generate`` scales and quantises the problem exactly as ``fixedpoint.core.FixedPointSolver`` does
(``fixedpoint.constants.prepare_setup``) and renders two files:

- ``<name>_problem.h``: the raw Q-format constants (gfo_problem, with rails and envelope for a
  network set up from the envelope), the scaled wrench of the problem file, the convergence
  tolerance (``fixedpoint.core.deadband``), the scaling back to physical units and the
  integer-only conversions of ``fixedpoint.units`` (``<name>_wrench_to_core`` from micro-newtons
  and micro-newton-metres, ``<name>_forces_from_core`` to micro-newtons); include it in one C file
  (its data are ``static const``);
- ``main.c``: initialise, set the wrench, run to convergence, print the forces in newtons.

The text is a pure function of the problem and the format: no timestamps, no paths, so
generating twice gives the same bytes.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from circuit.problem import GraspProblem
from fixedpoint.constants import FixedPointProblem, prepare_setup, problem_arrays
from fixedpoint.core import DEFAULT_MAX_STEPS, deadband
from fixedpoint.core_facts import PARABOLOID, PARABOLOID_DUAL, PYRAMID, PYRAMID_DUAL
from fixedpoint.dual_model import DualFixedProblem
from fixedpoint.dual_setup import DualSetup
from fixedpoint.envelope_units import NO_LIMITS, CoreLimits
from fixedpoint.qformat import DEFAULT_FRAC_BITS, FormatError
from fixedpoint.scaling import ScaledSetup, Scaling
from fixedpoint.units import IntegerUnits

LINE_WIDTH = 100
_IDENTIFIER = re.compile(r"[a-z][a-z0-9_]*")


@dataclass(frozen=True)
class GeneratedCode:
    """The generated files (name -> text) and what they were made from."""

    files: dict[str, str]
    setup: ScaledSetup | DualSetup
    fixed: FixedPointProblem | DualFixedProblem
    tolerance: int  # LSBs of the increment


def c_array(name: str, values) -> str:
    """``static const gfo_q name[N] = {...};`` wrapped at LINE_WIDTH (C has no empty arrays: an
    empty one is written as a single 0, which the core never reads)."""
    values = [int(v) for v in np.ravel(values)] or [0]
    lines, line = [], "   "
    for value in values:
        item = f" {value},"
        if len(line) + len(item) > LINE_WIDTH:
            lines.append(line)
            line = "   "
        line += item
    lines.append(line)
    return f"static const gfo_q {name}[{len(values)}] = {{\n" + "\n".join(lines) + "\n};\n"


def _defines(prefix: str, rows) -> list[str]:
    """``#define PREFIX_NAME value /* comment */`` lines, aligned."""
    width = max(len(f"{prefix}_{key} {value}") for key, value, _ in rows)
    return [f"#define {f'{prefix}_{key} {value}'.ljust(width)} /* {comment} */" for key, value, comment in rows]


def _units_text(setup: ScaledSetup | DualSetup, upper: str) -> list[str]:
    """The header's words on the units, for the dual map, the uniform scaling or the improved network."""
    if isinstance(setup, DualSetup):
        which = "pyramid's dual map (GFO_PYRAMID_DUAL)"
        if not setup.fixed.facets:
            which = "paraboloid's dual map (GFO_PARABOLOID_DUAL)"
        return [
            f" * The {which}, set up from the problem's data and its design",
            ' * envelope alone (docs/fixedpoint.md, "The dual map"). Every gfo_q holds value * 2^GFO_FRAC_BITS',
            f" * of the scaled problem: forces in units of {upper}_FORCE_UNIT newtons, lengths in units of",
            f" * {upper}_LENGTH_UNIT metres; the core whitens the wrench itself. rail_z and the envelope test",
            " * are in the problem: a load beyond the envelope ends gfo_run with GFO_OUTSIDE_ENVELOPE.",
        ]
    if isinstance(setup.scaling, Scaling):
        return [
            " * Every gfo_q holds value * 2^GFO_FRAC_BITS of the scaled problem: forces in units of",
            f" * {upper}_FORCE_UNIT newtons, lengths in units of {upper}_LENGTH_UNIT metres. A physical",
            " * wrench f (N, N m) enters as round(f_r / (FORCE_UNIT * D_r) * 2^GFO_FRAC_BITS), D = (1, 1, 1,",
            " * LENGTH_UNIT, LENGTH_UNIT, LENGTH_UNIT); a force leaves as raw * FORCE_UNIT / 2^GFO_FRAC_BITS.",
            " * The steps are the ones the Python side chose for this problem; a load far from the",
            " * problem file's may need them chosen again.",
        ]
    return [
        " * The improved network, set up from the problem's data and its design envelope alone (no",
        " * solver; docs/float_model.md): the core's wrench is L^-1 f_ext (the whitening, in the",
        " * conversion below), contact i's force is raw * force_unit[i] / 2^GFO_FRAC_BITS. The rails",
        " * and the envelope test are in the problem: a load beyond the envelope ends gfo_run with",
        " * GFO_OUTSIDE_ENVELOPE, and the core comes back by itself once the load is inside again.",
    ]


def _unit_defines(setup: ScaledSetup | DualSetup) -> list[tuple[str, str, str]]:
    """#define rows of the uniform units (none for the improved network's per-contact units)."""
    scaling = setup.scaling
    if not isinstance(scaling, Scaling):
        return []
    return [
        ("FORCE_UNIT", repr(scaling.force), "N per unit of scaled force"),
        ("LENGTH_UNIT", repr(scaling.length), "m per unit of scaled length"),
    ]


def _force_units(setup: ScaledSetup | DualSetup, m: int) -> list[float]:
    """Newtons per unit of each contact's scaled force."""
    scaling = setup.scaling
    return [scaling.force] * m if isinstance(scaling, Scaling) else [float(s) for s in scaling.contact_scale]


def integer_units(setup: ScaledSetup | DualSetup, frac_bits: int) -> IntegerUnits:
    """The integer conversions of a setup (fixedpoint.units), in micro-newtons and micro-newton-metres."""
    scaling = setup.scaling
    if isinstance(scaling, Scaling):
        return IntegerUnits.for_scaling(scaling.force, scaling.length, frac_bits)
    return IntegerUnits.for_matrix(np.linalg.inv(scaling.whitening), scaling.contact_scale, frac_bits)


def _header(
    physical: GraspProblem,
    setup: ScaledSetup | DualSetup,
    fixed: FixedPointProblem | DualFixedProblem,
    tolerance: int,
    name: str,
) -> str:
    fmt = fixed.format
    upper = name.upper()
    guard = f"{upper}_PROBLEM_H"
    wrench = fmt.quantise(setup.scaling.wrench(physical.wrench), "wrench")
    out = [
        f"/* {name}_problem.h - a grasp problem for the gfo core, generated by `gfonet codegen`.",
        " * Do not edit: generate it again from the problem file instead.",
        " *",
        f" * Friction model {physical.friction.name}, {physical.m} contacts, format {fmt.name} "
        f"(GFO_FRAC_BITS = {fmt.frac_bits}).",
        *_units_text(setup, upper),
        " *",
        " * The data are static const (they can live in flash): include this header in one C file.",
        " */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#include <stddef.h>",
        "#include <stdint.h>",
        "",
        '#include "gfo.h"',
        "",
        f"#if GFO_FRAC_BITS != {fmt.frac_bits}",
        f'#error "{name}_problem.h holds {fmt.name} constants: compile with -DGFO_FRAC_BITS={fmt.frac_bits}"',
        "#endif",
        f"#if GFO_MAX_CONTACTS < {fixed.m} || GFO_MAX_FACETS < {fixed.facets}",
        f'#error "{name}_problem.h needs GFO_MAX_CONTACTS >= {fixed.m} and GFO_MAX_FACETS >= {fixed.facets}"',
        "#endif",
        "",
        *_defines(
            upper,
            [
                ("CONTACTS", f"{fixed.m}", "contacts m"),
                ("FORCES", f"{3 * fixed.m}", "length of gfo_get_forces' buffer (3m)"),
                ("STATE", f"{fixed.state_size}", "length of the state u = (x, y, z)"),
                ("TOLERANCE", f"{tolerance}", "gfo_run's tolerance in LSBs: the map's deadband"),
                ("MAX_STEPS", f"{DEFAULT_MAX_STEPS}u", "a step budget for the cold start"),
                ("MOMENTUM", f"{int(fixed.momentum)}", "1: the core runs momentum with restart (gfo.h)"),
                *_unit_defines(setup),
            ],
        ),
        "",
        "/* the problem file's wrench, scaled */",
        c_array(f"{name}_wrench", wrench),
        *c_problem(name, fixed, setup.limits),
        integer_units(setup, fmt.frac_bits).c_source(name),
        f"#endif /* {guard} */",
    ]
    return "\n".join(out) + "\n"


MODEL_NAMES = {
    PARABOLOID: "GFO_PARABOLOID",
    PYRAMID: "GFO_PYRAMID",
    PYRAMID_DUAL: "GFO_PYRAMID_DUAL",
    PARABOLOID_DUAL: "GFO_PARABOLOID_DUAL",
}


def c_problem(prefix: str, fixed: FixedPointProblem | DualFixedProblem, limits: CoreLimits = NO_LIMITS) -> list[str]:
    """C definitions of the constant arrays ``{prefix}_<field>`` and the ``gfo_problem``
    ``{prefix}_problem`` that points to them, one string each (rails and envelope when given)."""
    own = fixed.arrays() if isinstance(fixed, DualFixedProblem) else problem_arrays(fixed)
    arrays = {**own, **limits.arrays()}
    model = MODEL_NAMES[fixed.model]
    fields = "".join(f"    .{field} = {prefix}_{field},\n" for field in arrays)
    fields += "    .momentum = 1,\n" if fixed.momentum else ""  # left out: 0
    return [c_array(f"{prefix}_{field}", values) for field, values in arrays.items()] + [
        f"static const gfo_problem {prefix}_problem = {{\n    .model = {model},\n    .contacts = {fixed.m},\n"
        f"    .facets = {fixed.facets},\n    .q_diagonal = {int(fixed.q_diagonal)},\n{fields}}};\n"
    ]


def _main_c(setup: ScaledSetup | DualSetup, fixed: FixedPointProblem | DualFixedProblem, name: str) -> str:
    upper = name.upper()
    units = ", ".join(repr(u) for u in _force_units(setup, fixed.m))
    return f"""\
/*
 * main.c - the minimal use of the gfo core on {name}_problem.h, generated by `gfonet codegen`.
 *
 * Build (gfo.h, gfo.c and gfo_messages.c, the texts printed below, come with gfonet, in
 * firmware_c/include and firmware_c/src):
 *
 *     cc -std=c99 -DGFO_FRAC_BITS={fixed.frac_bits} -Ipath/to/firmware_c/include -o grasp main.c
 *         path/to/firmware_c/src/gfo.c path/to/firmware_c/src/gfo_messages.c
 *
 * Runs the core from the cold start on the problem file's wrench until the convergence test passes,
 * then prints the contact forces [t1, t2, n] of each contact in its contact frame, in newtons.
 * Exit status: 0 converged, 1 not converged or saturated (the forces are not to be trusted),
 * 2 the core refused a call. In a control loop, call gfo_set_wrench and a short gfo_run every
 * tick instead: the solver keeps its state (warm start).
 */
#include <stdio.h>

#include "gfo.h"
#include "{name}_problem.h"

/* N per unit of each contact's scaled force: floating point only to print, never in the core (a
 * control loop uses {name}_forces_from_core, integers only) */
static const double force_unit[{upper}_CONTACTS] = {{{units}}};

int main(void)
{{
    static gfo_solver solver; /* static: large, keep it off the stack */
    gfo_q forces[{upper}_FORCES];
    gfo_info info;
    gfo_error error;
    int i;

    error = gfo_init(&solver, &{name}_problem);
    if (error == GFO_OK) {{
        error = gfo_set_wrench(&solver, {name}_wrench);
    }}
    if (error == GFO_OK) {{
        error = gfo_run(&solver, {upper}_MAX_STEPS, {upper}_TOLERANCE, &info);
    }}
    if (error == GFO_OK) {{
        error = gfo_get_forces(&solver, forces, {upper}_FORCES);
    }}
    if (error != GFO_OK) {{
        printf("error %d: %s\\n", (int)error, gfo_error_message(error));
        return 2;
    }}
    printf("%s after %u steps, %u saturations (Q%d.%d)\\n", gfo_status_message(info.status),
           (unsigned)info.steps, (unsigned)info.saturations, 31 - GFO_FRAC_BITS, GFO_FRAC_BITS);
    for (i = 0; i < {upper}_CONTACTS; ++i) {{ /* floating point only to print, never in the core */
        const double unit = force_unit[i] / (double)GFO_Q_ONE;
        printf("contact %d: t1 %+.9e  t2 %+.9e  n %+.9e N\\n", i + 1, forces[3 * i] * unit,
               forces[3 * i + 1] * unit, forces[3 * i + 2] * unit);
    }}
    return info.status == GFO_CONVERGED ? 0 : 1;
}}
"""


def generate(
    physical: GraspProblem,
    frac_bits: int = DEFAULT_FRAC_BITS,
    name: str = "grasp",
    u_star=None,
    network: str | None = None,
    momentum: bool = False,
) -> GeneratedCode:
    """The header and the example for ``physical`` in Q(31-F).F, F = ``frac_bits``.

    ``name`` (lower case C identifier) prefixes every generated symbol and the header's file name.
    ``network`` ('improved' or 'paper') sets the core up from the data and the design envelope
    alone (``fixedpoint.scaling.design_for_format``: no solver, rails and envelope test included);
    'dual' the pyramid's or the paraboloid's dual map, from the envelope too
    (``fixedpoint.dual_setup.design_dual``);
    None scales at the optimum, ``u_star`` (the physical optimum as a state) or the reference
    solver's. ``momentum`` (with ``network``, the pyramid only) turns the core's momentum on, with
    the constant-step momentum map's steps (``fixedpoint.scaling.momentum_steps``).
    Raises FormatError when the problem cannot be scaled into the format (the message names a
    format that fits) or ``name`` is not a usable identifier."""
    if not isinstance(name, str) or not _IDENTIFIER.fullmatch(name) or name.startswith("gfo"):
        raise FormatError(f"name: expected a lower-case C identifier not starting with 'gfo', got {name!r}")
    setup, fixed = prepare_setup(physical, frac_bits, u_star, network, momentum)
    tolerance = deadband(fixed)
    files = {
        f"{name}_problem.h": _header(physical, setup, fixed, tolerance, name),
        "main.c": _main_c(setup, fixed, name),
    }
    return GeneratedCode(files, setup, fixed, tolerance)
