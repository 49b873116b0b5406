"""The C core with and without its momentum on seeded real pyramid:20 grasps (docs/fixedpoint.md,
"Momentum"); prints the tables.

    python3 scripts/core_momentum.py            # m = 4, 8, 16, 8 grasps each (a few minutes)
    python3 scripts/core_momentum.py --count 3  # fewer grasps

Per grasp, both solvers are set up from the data and the design envelope alone
(``FixedPointSolver(problem, network="improved")`` and the same with ``momentum=True``, Q7.24) in the
same run, on the same grasps (``circuit.grasps.real_grasp``, seeded, kept when Clarabel solves them
and the envelope setup holds):

- cold: one ``solve()`` (gfo_run from the cold start to the convergence test, tolerance
  ``deadband``, at most 100,000 steps): status, steps, wall time of the C call (best of 3), and the force error
  |x - x*| / |x*| against Clarabel's optimum x*;
- warm ticks from the converged state, as in a control loop: the load turned by 2 degrees about
  the x axis, and the load times 3; single steps until |x - x*| <= 1e-4 |x*| for the new load's
  optimum (at most 20,000 steps).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from circuit.grasps import SHAPES, real_grasp
from circuit.problem import GraspProblem, ProblemError
from circuit.reference import ReferenceSolverError, reference_solve
from fixedpoint.core import FixedPointSolver
from fixedpoint.qformat import FormatError

SEED, FRICTION, CONTACTS = 2026, "pyramid:20", (4, 8, 16)
COLD_CAP, WARM_CAP, WARM_ERROR, TURN_DEGREES, JUMP = 100_000, 20_000, 1e-4, 2.0, 3.0
TIMING_REPEATS = 3


def turned(wrench: np.ndarray, degrees: float) -> np.ndarray:
    a = np.radians(degrees)
    turn = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    return np.concatenate([turn @ wrench[:3], turn @ wrench[3:]])


def error(forces: np.ndarray, x_star: np.ndarray) -> float:
    return float(np.linalg.norm(np.ravel(forces) - x_star) / np.linalg.norm(x_star))


def grasps(rng, m: int, count: int) -> list[tuple[GraspProblem, np.ndarray]]:
    """Seeded grasps that Clarabel solves and that both setups accept, with the optimum's forces."""
    out: list[tuple[GraspProblem, np.ndarray]] = []
    drawn = 0
    while len(out) < count and drawn < 50 * count:
        problem = real_grasp(rng, m, FRICTION, SHAPES[drawn % len(SHAPES)])
        drawn += 1
        try:
            ref = reference_solve(problem)
            FixedPointSolver(problem, network="improved", momentum=True)
        except (ReferenceSolverError, ProblemError, FormatError):
            continue
        if ref.success:
            out.append((problem, np.asarray(ref.x)))
    return out


def warm_steps(solver: FixedPointSolver, wrench: np.ndarray, x_star: np.ndarray) -> int:
    """Single steps after ``set_wrench`` until the forces are within WARM_ERROR of x_star."""
    solver.set_wrench(wrench)
    for steps in range(1, WARM_CAP + 1):
        solver.run(1)
        if error(solver.forces, x_star) <= WARM_ERROR:
            return steps
    return WARM_CAP


def measure(problem: GraspProblem, x_star: np.ndarray, momentum: bool) -> dict:
    solver = FixedPointSolver(problem, network="improved", momentum=momentum)
    seconds = np.inf
    for _ in range(TIMING_REPEATS):  # the same run each time: the best time is the least disturbed one
        start = time.perf_counter()
        cold = solver.solve(COLD_CAP)
        seconds = min(seconds, time.perf_counter() - start)
    settled = solver.core.state
    out = {"status": cold.status, "steps": cold.steps, "ms": 1e3 * seconds, "error": error(cold.forces, x_star)}
    for name, wrench in (("turn", turned(problem.wrench, TURN_DEGREES)), ("jump", JUMP * problem.wrench)):
        target = np.asarray(reference_solve(problem.with_wrench(wrench)).x)
        solver.core.state = settled
        out[name] = warm_steps(solver, wrench, target)
    return out


def summary(values, digits: int = 0) -> str:
    values = np.asarray(values, dtype=float)
    return f"{np.median(values):,.{digits}f} / {values.max():,.{digits}f}"


def errors(values) -> str:
    return f"{np.median(values):.1e} / {np.max(values):.1e}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=8, help="grasps per m (default 8)")
    args = parser.parse_args()
    rng = np.random.default_rng(SEED)
    rows = []
    for m in CONTACTS:
        for index, (problem, x_star) in enumerate(grasps(rng, m, args.count)):
            plain_run, fast_run = measure(problem, x_star, False), measure(problem, x_star, True)
            rows.append((m, index, plain_run, fast_run))
            print(
                f"m={m} #{index}: plain {plain_run['status']} {plain_run['steps']} steps {plain_run['ms']:.2f} ms "
                f"err {plain_run['error']:.1e} turn {plain_run['turn']} jump {plain_run['jump']} | momentum {fast_run['status']} "
                f"{fast_run['steps']} steps {fast_run['ms']:.2f} ms err {fast_run['error']:.1e} turn {fast_run['turn']} "
                f"jump {fast_run['jump']}",
                flush=True,
            )
    print()
    print(
        "| m | grasps | cold steps, plain (median / max) | cold steps, momentum | steps ratio (median, min) "
        "| cold ms, plain | cold ms, momentum | time ratio (median) | force error, plain (median / max) "
        "| force error, momentum (median / max) | 2 degree tick, plain / momentum (median / max) "
        "| x3 jump, plain / momentum (median / max) | not converged (plain, momentum) |"
    )
    print("|---" * 13 + "|")
    for m in CONTACTS:
        here = [(p, f) for mm, _, p, f in rows if mm == m]
        if not here:
            continue
        plain, fast = [p for p, _ in here], [f for _, f in here]
        steps = np.array([p["steps"] / f["steps"] for p, f in here])
        times = np.array([p["ms"] / f["ms"] for p, f in here])
        print(
            f"| {m} | {len(here)} | {summary([p['steps'] for p in plain])} | {summary([f['steps'] for f in fast])} "
            f"| {np.median(steps):.1f}x, {steps.min():.1f}x | {summary([p['ms'] for p in plain], 2)} "
            f"| {summary([f['ms'] for f in fast], 2)} | {np.median(times):.1f}x "
            f"| {errors([p['error'] for p in plain])} | {errors([f['error'] for f in fast])} "
            f"| {summary([p['turn'] for p in plain])} / {summary([f['turn'] for f in fast])} "
            f"| {summary([p['jump'] for p in plain])} / {summary([f['jump'] for f in fast])} "
            f"| {sum(p['status'] != 'converged' for p in plain)}, {sum(f['status'] != 'converged' for f in fast)} |"
        )


if __name__ == "__main__":
    main()
