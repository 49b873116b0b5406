"""The C core's dual map (GFO_PYRAMID_DUAL) against its primal-dual map on real grasps.

    PYTHONPATH=. python3 scripts/dual_core_study.py [--grasps 12] [--m 3 4 6 8 12 16 30] [--ticks 60]

For each m, the grasps of benchmarks/convergence_benchmark.draw_grasps (pyramid:20, seed 2026 + m)
that the reference solver (Clarabel) solves, each set up from the envelope alone in three ways:
FixedPointSolver(problem, network="dual") without and with momentum, and
FixedPointSolver(problem, network="improved", momentum=True); cold start, run to the core's own
convergence test (cap MAX_STEPS): converged fraction, steps median / max (converged runs) and the
relative force error against the reference (median / max over the converged runs). A setup that
refuses a grasp (no squeeze, a constant that does not fit) is counted as refused.

Then a control loop on the first three m = 4 grasps every setup accepts: the load turns by 2
degrees per tick about the vertical, x3 for the second sixth of the ticks from a third on, x1/3
from two thirds on, nominal at the end (benchmarks/convergence_benchmark.loop_loads);
per tick set_wrench (the state kept: a warm start) and steps until the forces are within LOOP_TOL
of the tick's reference optimum or the core's convergence test passes (benchmarks'
``_tick``): steps per tick median / max, the ticks that ended (by the core's test) above LOOP_TOL,
the largest error at the end of a tick, and divergences (error > 1e-2). Nothing here is a test; the numbers are in the dual-core report.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.convergence_benchmark import LOOP_TOL, _tick, draw_grasps, loop_loads, relative  # noqa: E402
from circuit.problem import ProblemError  # noqa: E402
from fixedpoint.core import FixedPointSolver  # noqa: E402
from fixedpoint.qformat import FormatError  # noqa: E402

MAX_STEPS = 20_000
SETUPS = {
    "dual": dict(network="dual", momentum=False),
    "dual + momentum": dict(network="dual", momentum=True),
    "improved + momentum": dict(network="improved", momentum=True),
}


def make(problem, setup: str):
    """The solver in ``setup``, or None when the setup refuses the grasp."""
    try:
        return FixedPointSolver(problem, **SETUPS[setup])
    except (ProblemError, FormatError):
        return None


def cold(problem, ref, setup: str):
    """(converged, steps, error) of a cold solve, or None when refused."""
    solver = make(problem, setup)
    if solver is None:
        return None
    result = solver.solve(MAX_STEPS)
    return result.success, result.steps, relative(result.forces, ref.x)


def spread(values, fmt: str) -> str:
    return f"{format(np.median(values), fmt)} / {format(np.max(values), fmt)}" if len(values) else "-"


def cold_table(m_values, per_cell: int) -> list[str]:
    lines = [
        "| m | grasps | setup | refused | converged | steps median / max | error median / max |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in m_values:
        grasps, _ = draw_grasps(np.random.default_rng(2026 + m), "pyramid:20", m, per_cell)
        for setup in SETUPS:
            runs = [cold(problem, ref, setup) for problem, ref in grasps]
            done = [r for r in runs if r is not None]
            ok = [r for r in done if r[0]]
            lines.append(
                f"| {m} | {len(grasps)} | {setup} | {len(runs) - len(done)} | {len(ok)}/{len(done)} | "
                f"{spread([r[1] for r in ok], '.0f')} | {spread([r[2] for r in ok], '.1e')} |"
            )
        print(f"m = {m} done", file=sys.stderr)
    return lines


def loop_run(problem, setup: str, ticks: int):
    """Per tick (steps, error) of the warm-started loop, or None when the setup refuses."""
    solver = make(problem, setup)
    if solver is None:
        return None
    solver.solve(MAX_STEPS)
    out = []
    for wrench, truth in loop_loads(problem, ticks):
        solver.set_wrench(wrench)
        steps, error, _ = _tick(solver, truth)
        out.append((steps, error))
    return out


def loop_table(ticks: int) -> list[str]:
    grasps, _ = draw_grasps(np.random.default_rng(2026 + 4), "pyramid:20", 4, 12)
    accepted = [p for p, _ in grasps if all(make(p, setup) is not None for setup in SETUPS)][:3]
    lines = [
        f"| setup | grasps | ticks | steps per tick to {LOOP_TOL:g} median / max | ticks ending above {LOOP_TOL:g} | "
        "error max | divergences |",
        "|---|---|---|---|---|---|---|",
    ]
    for setup in SETUPS:
        runs = [loop_run(p, setup, ticks) or [] for p in accepted]
        ticks_run = [t for run in runs for t in run]
        steps = [s for s, _ in ticks_run]
        errors = np.array([e for _, e in ticks_run])
        lines.append(
            f"| {setup} | {len(accepted)} | {len(ticks_run)} | {spread(steps, '.0f')} | "
            f"{int(np.sum(errors > LOOP_TOL))} | {errors.max():.1e} | {int(np.sum(errors > 1e-2))} |"
        )
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grasps", type=int, default=12, help="grasps per m")
    parser.add_argument("--m", type=int, nargs="+", default=[3, 4, 6, 8, 12, 16, 30], help="contact counts")
    parser.add_argument("--ticks", type=int, default=60, help="control-loop ticks per grasp")
    parser.add_argument("--loop-only", action="store_true", help="only the control loop")
    args = parser.parse_args(argv)
    if not args.loop_only:
        print("\n".join(cold_table(args.m, args.grasps)))
        print()
    print("\n".join(loop_table(args.ticks)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
