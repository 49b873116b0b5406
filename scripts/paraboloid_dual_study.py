"""The C core's paraboloid dual map (GFO_PARABOLOID_DUAL) beside its tuned paraboloid setup on real
grasps.

    PYTHONPATH=. python3 scripts/paraboloid_dual_study.py [--grasps 12] [--m 3 4 6 8 12 16 30]

For each m, the grasps of benchmarks/convergence_benchmark.draw_grasps (paraboloid, seed 2026 + m)
that the reference solver (Clarabel) solves, each run by the C core in two setups:
FixedPointSolver(problem, network="dual", momentum=True) (set up from the envelope alone) and
FixedPointSolver(problem) (the primal-dual map's steps tuned at the reference optimum); cold start,
run to the core's own convergence test (cap MAX_STEPS): converged runs out of the accepted ones,
steps median / max and the relative force error against the reference, median / max (converged
runs). A setup that refuses a grasp is counted as refused, by the field its error names.
``--oracle`` adds the dual map set up with Z = |z~*| from the reference (not a setup: it shows what
a tighter envelope bound would give). Nothing here is a test; the numbers are in docs/fixedpoint.md.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.convergence_benchmark import draw_grasps, relative  # noqa: E402
from circuit.problem import ProblemError  # noqa: E402
from fixedpoint.binding import COMPILED_FRAC_BITS, CCore  # noqa: E402
from fixedpoint.core import DUAL_TOLERANCE, FixedPointSolver  # noqa: E402
from fixedpoint.dual_setup import DualBounds, design_dual  # noqa: E402
from fixedpoint.qformat import FormatError  # noqa: E402

MAX_STEPS = 20_000
SETUPS = {"dual + momentum": dict(network="dual", momentum=True), "tuned": {}}
ORACLE = "dual + momentum, Z = |z~*|"


def cold(problem, ref, setup: str):
    """(converged, steps, error) of a cold solve, or the refused field (the text before ':')."""
    if setup == ORACLE:
        return oracle(problem, ref)
    try:
        solver = FixedPointSolver(problem, **SETUPS[setup])
    except (ProblemError, FormatError) as error:
        return str(error).split(":")[0]
    result = solver.solve(MAX_STEPS)
    return result.success, result.steps, relative(result.forces, ref.x)


def oracle(problem, ref):
    """(converged, steps, error) of a cold solve of the core's paraboloid dual map with momentum set
    up with Z = |z~*| from the reference instead of the envelope's bound (an oracle, not a setup),
    or the refused field."""
    bounds = DualBounds(float(np.linalg.norm(ref.x)), float(np.max(ref.y)), float(np.linalg.norm(problem.G.T @ ref.z)))
    try:
        setup = design_dual(problem, COMPILED_FRAC_BITS, True, bounds)
    except (ProblemError, FormatError) as error:
        return str(error).split(":")[0]
    core = CCore(setup.fixed, setup.limits)
    core.set_wrench(setup.fixed.format.quantise(setup.scaling.wrench(problem.wrench)))
    info = core.run(MAX_STEPS, DUAL_TOLERANCE)
    forces = setup.scaling.forces(setup.fixed.format.to_real(core.forces))
    return info.status == "converged", info.steps, relative(forces, ref.x)


def spread(values, fmt: str) -> str:
    return f"{format(np.median(values), fmt)} / {format(np.max(values), fmt)}" if len(values) else "-"


def cold_table(m_values, per_cell: int, with_oracle: bool) -> list[str]:
    lines = [
        "| m | grasps | setup | refused (by field) | converged | steps median / max | error median / max |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in m_values:
        grasps, _ = draw_grasps(np.random.default_rng(2026 + m), "paraboloid", m, per_cell)
        for setup in [*SETUPS, ORACLE] if with_oracle else SETUPS:
            runs = [cold(problem, ref, setup) for problem, ref in grasps]
            refused = Counter(r for r in runs if isinstance(r, str))
            done = [r for r in runs if not isinstance(r, str)]
            ok = [r for r in done if r[0]]
            why = ", ".join(f"{field} {count}" for field, count in sorted(refused.items())) or "0"
            lines.append(
                f"| {m} | {len(grasps)} | {setup} | {why} | {len(ok)}/{len(done)} | "
                f"{spread([r[1] for r in ok], '.0f')} | {spread([r[2] for r in ok], '.1e')} |"
            )
        print(f"m = {m} done", file=sys.stderr)
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grasps", type=int, default=12, help="grasps per m")
    parser.add_argument("--m", type=int, nargs="+", default=[3, 4, 6, 8, 12, 16, 30], help="contact counts")
    parser.add_argument("--oracle", action="store_true", help="also the setup with Z = |z~*| from the reference")
    args = parser.parse_args(argv)
    print("\n".join(cold_table(args.m, args.grasps, args.oracle)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
