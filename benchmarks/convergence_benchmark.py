"""Convergence on real grasps: the networks' steps, setup and C-core times beside Clarabel, ECOS and
OSQP, on a seeded distribution of grasps (circuit.grasps.real_grasp), and a control loop.

    PYTHONPATH=. python3 benchmarks/convergence_benchmark.py [--quick] [--out docs/performance.md]

For each friction model (paraboloid, pyramid:20) and m in M_VALUES, GRASPS_PER_CELL grasps that the
reference solver (Clarabel, refined) solves at their nominal load; "envelope not holdable" counts
those for which the reference finds one of 36 loads on the envelope's boundary infeasible (no
design can hold them), "no design (holdable)" the grasps the data-only design refused, and in
brackets those of them whose 36 probe loads the reference holds:

- ``tuned``: the paper's network with the step rule tuned at the reference optimum
  (circuit.discrete.stable_scheme, the setup of FixedPointSolver and --method discrete today);
- ``paper`` and ``improved``: the networks set up from the data and the envelope alone
  (circuit.preconditioning.design, no solver), and ``improved + momentum``, the improved
  network's map with momentum and restart on its dual integrators (circuit.acceleration);
- ``dual`` and ``dual + momentum``: the dual network's map (circuit.dual_network, six integrators
  on the whitened G, a projection per contact; from the data alone), plain and with momentum and
  restart;
- the float map's steps until the relative force error is <= 1e-6 (cold start, cap MAX_STEPS),
  setup time of each rule, the C core (Q7.24; tuned at the optimum, improved from the envelope
  alone, improved with the core's momentum, the pyramid only, and the core's dual map for the
  pyramid, without and with momentum) time per cold solve and its error;
- Clarabel, ECOS (both models) and OSQP (pyramid) times and relative force errors against the
  refined reference;
- ``gfonet.solve(problem, 'network')`` as a user runs it (continuous time, default weights) on the
  first NETWORK_GRASPS grasps of each cell: solved within 1e-5 of the reference or not, its time.

The control-loop part runs the C core in each setup on the first LOOP_GRASPS m = 4 grasps it
accepts, on a slowly rotating load with jumps x3 and x1/3 (inside the envelope): steps per tick
until within LOOP_TOL, errors, divergences (error > 1e-2) and saturated ticks. The tables are
written into the performance document between markers. Times depend on the machine; nothing here
is a test.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from circuit.acceleration import accelerated  # noqa: E402
from circuit.discrete import stable_scheme  # noqa: E402
from circuit.dual_network import DualMap, dual_network  # noqa: E402
from circuit.friction import Paraboloid  # noqa: E402
from circuit.grasps import SHAPES, real_grasp  # noqa: E402
from circuit.network import initial_state  # noqa: E402
from circuit.preconditioning import design  # noqa: E402
from circuit.problem import GraspProblem, ProblemError  # noqa: E402
from circuit.reference import ReferenceSolverError, _clarabel, _model, can_resist, reference_solve  # noqa: E402

MODELS = ("paraboloid", "pyramid:20")
M_VALUES = (3, 4, 6, 8, 12, 16, 30)
GRASPS_PER_CELL = 15
QUICK_M_VALUES = (3, 4)
QUICK_GRASPS_PER_CELL = 2
MAX_STEPS = 10_000
TOL = 1e-6
SEED = 2026
BEGIN, END = "<!-- convergence-benchmark:begin -->", "<!-- convergence-benchmark:end -->"


def steps_to_tolerance(problem: GraspProblem, scheme, x_star, forces=lambda x: x, max_steps: int = MAX_STEPS):
    """Float map steps (a DiscreteScheme, or an AcceleratedScheme with momentum) from the cold start
    until |x - x*| <= TOL |x*| (checked every 5), None if it diverged, max_steps if it did not get
    there."""
    u, n, scale = initial_state(problem), 3 * problem.m, float(np.linalg.norm(x_star))
    advance = scheme.stepper(problem, u)
    with np.errstate(all="ignore"):
        for k in range(1, max_steps + 1):
            u = advance(u)
            if k % 5 == 0:
                error = np.linalg.norm(forces(u[:n]) - x_star) / scale
                if not np.isfinite(error) or error > 1e6:
                    return None
                if error <= TOL:
                    return k
    return max_steps


def dual_steps(net, x_star, momentum: bool, max_steps: int = MAX_STEPS):
    """Steps of the dual network's map (circuit.dual_network) from z = 0 until |x - x*| <= TOL |x*|
    (checked every 5, as ``steps_to_tolerance``), max_steps if it did not get there."""
    advance, scale = DualMap(net, net.problem.wrench, None, momentum), float(np.linalg.norm(x_star))
    for k in range(1, max_steps + 1):
        x = advance.step()
        if k % 5 == 0 and np.linalg.norm(x - x_star) <= TOL * scale:
            return k
    return max_steps


def timed(function, *args, repeats: int = 1, **kwargs):
    best, out = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        out = function(*args, **kwargs)
        best = min(best, time.perf_counter() - start)
    return best, out


def clarabel_forces(problem: GraspProblem) -> np.ndarray:
    model, scale = _model(problem), problem.force_scale
    return np.asarray(_clarabel(problem, model, scale, True).x) * scale


def ecos_forces(problem: GraspProblem) -> np.ndarray:
    """minimise tau + q'x s.t. x'Qx/2 <= tau (a second-order cone), the friction model as cones
    (the paraboloid |t|^2 <= mu n as |(t, (mu n - 1)/2)| <= (mu n + 1)/2) or linear rows, G x = -f."""
    import ecos

    n = 3 * problem.m
    L = np.linalg.cholesky(problem.Q)
    objective = np.zeros((n + 2, n + 1))
    objective[0, n] = objective[n + 1, n] = -1
    objective[1 : n + 1, :n] = -L.T
    rows, h, socs, linear = [objective], [np.r_[0.5, np.zeros(n), -0.5]], [n + 2], []
    if isinstance(problem.friction, Paraboloid):
        for i, mu in enumerate(problem.mu):
            block = np.zeros((4, n + 1))
            block[0, 3 * i + 2] = block[3, 3 * i + 2] = -mu / 2
            block[1, 3 * i] = block[2, 3 * i + 1] = -1
            rows.append(block)
            h.append(np.array([0.5, 0, 0, -0.5]))
            socs.append(4)
    else:
        k = problem.friction.facets
        angles = 2 * np.pi * np.arange(k) / k
        for i, mu in enumerate(problem.mu * np.cos(np.pi / k)):
            block = np.zeros((k, n + 1))
            block[:, 3 * i], block[:, 3 * i + 1], block[:, 3 * i + 2] = np.cos(angles), np.sin(angles), -mu
            linear.append(block)
    G = np.vstack(linear + rows)
    hh = np.concatenate([np.zeros(sum(len(b) for b in linear))] + h)
    result = ecos.solve(
        np.r_[problem.q, 1.0],
        sp.csc_matrix(G),
        hh,
        {"l": sum(len(b) for b in linear), "q": socs},
        sp.csc_matrix(np.hstack([problem.G, np.zeros((6, 1))])),
        -problem.wrench,
        verbose=False,
    )
    return np.asarray(result["x"][:n])


def osqp_forces(problem: GraspProblem) -> np.ndarray:
    """The pyramid's QP: minimise x'Qx/2 + q'x s.t. G x = -f, facet rows <= 0."""
    import osqp

    k = problem.friction.facets
    angles = 2 * np.pi * np.arange(k) / k
    n = 3 * problem.m
    facets = np.zeros((problem.m * k, n))
    for i, mu in enumerate(problem.mu * np.cos(np.pi / k)):
        facets[i * k : (i + 1) * k, 3 * i : 3 * i + 3] = np.column_stack(
            [np.cos(angles), np.sin(angles), np.full(k, -mu)]
        )
    A = sp.csc_matrix(np.vstack([problem.G, facets]))
    lower = np.r_[-problem.wrench, np.full(problem.m * k, -np.inf)]
    upper = np.r_[-problem.wrench, np.zeros(problem.m * k)]
    solver = osqp.OSQP()
    solver.setup(
        sp.csc_matrix(np.triu(problem.Q)), problem.q, A, lower, upper, verbose=False, eps_abs=1e-9, eps_rel=1e-9
    )
    result = solver.solve(raise_error=False)
    if result.info.status != "solved":  # an unconverged answer is a failure to report, not an error to average
        raise RuntimeError(f"OSQP ended {result.info.status!r}")
    return np.asarray(result.x)


def draw_grasps(rng, friction: str, m: int, count: int):
    """Seeded grasps that the reference solves (and how many were drawn)."""
    out: list = []
    drawn = 0
    while len(out) < count and drawn < 200 * count:
        drawn += 1
        problem = real_grasp(rng, m, friction, SHAPES[drawn % len(SHAPES)])
        try:
            ref = reference_solve(problem)
        except ReferenceSolverError:
            continue
        if ref.success:
            out.append((problem, ref))
    return out, drawn


def relative(x, x_star) -> float:
    return float(np.linalg.norm(np.ravel(x) - x_star) / np.linalg.norm(x_star))


def envelope_probes(problem: GraspProblem) -> np.ndarray:
    """36 loads on the boundary of the design envelope: each force +-max_force e_i with each
    torque +-max_torque e_j."""
    env, axes = problem.design_envelope, np.vstack([np.eye(3), -np.eye(3)])
    return np.array([np.r_[env.max_force * f, env.max_torque * t] for f in axes for t in axes])


def holds_envelope(problem: GraspProblem) -> bool:
    """Whether the reference finds every probe load of the envelope feasible (a necessary check:
    a grasp that fails it cannot hold its envelope, whatever the design)."""
    try:
        return all(can_resist(problem.with_wrench(load)) for load in envelope_probes(problem))
    except ReferenceSolverError:
        return False


def grasp_row(problem: GraspProblem, ref, index: int = 0) -> dict:

    row = {"holdable": holds_envelope(problem)}
    t_ref, _ = timed(reference_solve, problem)
    try:
        t, scheme = timed(stable_scheme, problem, ref.state)
        row["setup_tuned"] = t + t_ref
        row["tuned"] = steps_to_tolerance(problem, scheme, ref.x)
    except ValueError:  # NoStableScheme: the tuned rule found no step (counted as not converged)
        row["setup_tuned"], row["tuned"] = np.nan, None
    for network in ("paper", "improved"):
        try:
            t, made = timed(design, problem, network, repeats=3)
        except ProblemError:  # the envelope bounds could not be constructed: no design
            row[f"setup_{network}"], row[network], row["no_design"] = np.nan, None, True
            row["setup_momentum"], row["momentum"] = np.nan, None
            continue
        row[f"setup_{network}"] = t
        row[network] = steps_to_tolerance(made.problem, made.scheme(), ref.x, made.preconditioner.forces)
        if network == "improved":
            t_momentum, fast = timed(accelerated, made, repeats=3)
            row["setup_momentum"] = t + t_momentum
            row["momentum"] = steps_to_tolerance(made.problem, fast, ref.x, made.preconditioner.forces)
    try:
        t, net = timed(dual_network, problem, repeats=3)
        row["dual"], row["dual plain"] = dual_steps(net, ref.x, True), dual_steps(net, ref.x, False)
    except ProblemError:  # G nearly rank-deficient: counted as not converged
        t, row["dual"], row["dual plain"] = np.nan, None, None
    row["setup_dual"] = row["setup_dual plain"] = t
    for setup in CORE_SETUPS:
        row.update(core_row(problem, ref, setup))
    row.update(network_method_row(problem, ref) if index < NETWORK_GRASPS else {"network_method": None})
    for name, peer in (("clarabel", clarabel_forces), ("ecos", ecos_forces), ("osqp", osqp_forces)):
        if name == "osqp" and isinstance(problem.friction, Paraboloid):
            continue
        try:
            t, x = timed(peer, problem, repeats=3)
            row[f"{name}_time"], row[f"{name}_error"] = t, relative(x, ref.x)
        except Exception as err:  # a peer's failure is a result to report, not a crash
            row[f"{name}_time"], row[f"{name}_error"] = np.nan, np.nan
            print(f"  {name} failed: {err}", file=sys.stderr)
    return row


CORE_SETUPS = ("tuned", "improved", "improved + momentum", "dual", "dual + momentum")
NETWORK_GRASPS = 5  # per cell: the continuous-time method runs on the first five (seconds each)
LOOP_GRASPS = 3  # per setup: the first m = 4 grasps the setup accepts


def _core_key(setup: str) -> str:
    return {
        "tuned": "core",
        "improved": "core_improved",
        "improved + momentum": "core_momentum",
        "dual": "core_dual",
        "dual + momentum": "core_dual_momentum",
    }[setup]


def core_row(problem: GraspProblem, ref, setup: str) -> dict:
    """One cold solve of the C core (Q7.24) in ``setup``: its time, its error against the reference
    and whether it converged; nan and False where the setup is refused."""
    key = _core_key(setup)
    try:
        solver = _core_solver(problem, ref, setup)
        t, result = timed(solver.solve, repeats=3)
        return {f"{key}_time": t, f"{key}_error": relative(result.forces, ref.x), f"{key}_ok": result.success}
    except ValueError:  # no tuned scheme, no design from the envelope, or no format holds it
        return {f"{key}_time": np.nan, f"{key}_error": np.nan, f"{key}_ok": False}


def network_method_row(problem: GraspProblem, ref) -> dict:
    """``gfonet.solve(problem, 'network')`` as a user runs it (its default network): whether it
    solved to 1e-5 of the reference, which network ran and its time."""
    import gfonet

    t, result = timed(gfonet.solve, problem, "network")
    solved = result.solved and relative(result.forces, ref.x) <= 1e-5
    return {"network_method": (solved, result.diagnostics.get("network"), t)}


def _stats(values):
    finite = [v for v in values if v is not None]
    if not finite:
        return "-", "-", "-"
    return f"{np.median(finite):.0f}", f"{np.percentile(finite, 95):.0f}", f"{max(finite):.0f}"


def _converged(values) -> str:
    ok = sum(v is not None and v < MAX_STEPS for v in values)
    return f"{100 * ok / len(values):.0f}%" if values else "-"


ENVELOPE_DESIGNS = ("paper", "improved", "momentum")  # the grasp table's rows set up by ``design``


def grasp_table(rows_by_cell) -> list[str]:
    lines = [
        "| model | m | grasps (drawn) | envelope not holdable | network | no design (holdable) | converged |"
        " steps median / p95 / max | setup ms (median) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for (friction, m), (rows, drawn) in rows_by_cell.items():
        unholdable = sum(not r["holdable"] for r in rows)
        for network in ("tuned", "paper", "improved", "momentum", "dual", "dual plain"):
            designed = network in ENVELOPE_DESIGNS  # the others need no envelope design
            missing = sum(designed and r.get("no_design", False) for r in rows)
            refused = sum(designed and r.get("no_design", False) and r["holdable"] for r in rows)
            values = [r[network] for r in rows if not (designed and r.get("no_design", False))]
            med, p95, top = _stats(values)
            setups = [r[f"setup_{network}"] for r in rows if np.isfinite(r[f"setup_{network}"])]
            setup = f"{np.median(setups) * 1e3:.1f}" if setups else "-"
            name = {"momentum": "improved + momentum", "dual": "dual + momentum", "dual plain": "dual"}.get(
                network, network
            )
            lines.append(
                f"| {friction} | {m} | {len(rows)} ({drawn}) | {unholdable} | {name} | {missing} ({refused}) | "
                f"{_converged(values)} | "
                f"{med} / {p95} / {top} | {setup} |"
            )
    return lines


def _summary(rows, key, reduce):
    """reduce() of the finite values of ``key`` over the rows, nan when there are none."""
    values = [r[key] for r in rows if key in r and np.isfinite(r[key])]
    return reduce(values) if values else np.nan


def peer_table(rows_by_cell) -> list[str]:
    lines = [
        "| model | m | C core setup | core us | core error max | core converged | Clarabel us | ECOS us | OSQP us |"
        " Clarabel err | ECOS err | OSQP err | core / Clarabel |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (friction, m), (rows, _) in rows_by_cell.items():
        med, worst = (
            (lambda key, rows=rows: _summary(rows, key, np.median)),
            (lambda key, rows=rows: _summary(rows, key, max)),
        )
        for setup in CORE_SETUPS:
            key = _core_key(setup)
            ok = sum(r[f"{key}_ok"] for r in rows)
            tried = sum(np.isfinite(r[f"{key}_time"]) for r in rows)
            lines.append(
                f"| {friction} | {m} | {setup} | {med(f'{key}_time') * 1e6:.0f} | {worst(f'{key}_error'):.1e} | "
                f"{ok}/{tried} | {med('clarabel_time') * 1e6:.0f} | {med('ecos_time') * 1e6:.0f} | "
                f"{med('osqp_time') * 1e6:.0f} | {worst('clarabel_error'):.1e} | {worst('ecos_error'):.1e} | "
                f"{worst('osqp_error'):.1e} | {med(f'{key}_time') / med('clarabel_time'):.2f} |"
            )
    return lines


def _networks_ran(runs) -> str:
    """How many runs each network made, e.g. 'dual 5' or 'improved 4, paper 1'."""
    names = [net for _, net, _ in runs]
    return ", ".join(f"{name} {names.count(name)}" for name in sorted(set(names))) or "-"


def network_method_table(rows_by_cell) -> list[str]:
    lines = [
        "| model | m | grasps run | solved | network that ran | seconds median / max |",
        "|---|---|---|---|---|---|",
    ]
    for (friction, m), (rows, _) in rows_by_cell.items():
        runs = [r["network_method"] for r in rows if r["network_method"] is not None]
        times = [t for _, _, t in runs]
        spread = f"{np.median(times):.2f} / {max(times):.2f}" if times else "-"
        lines.append(
            f"| {friction} | {m} | {len(runs)} | {sum(ok for ok, _, _ in runs)}/{len(runs)} | "
            f"{_networks_ran(runs)} | {spread} |"
        )
    return lines


LOOP_TOL = 1e-4  # a control tick is done when the forces are this close (relative) to the new optimum
LOOP_STEP_CAP = 5_000  # steps a tick may take before it counts as diverged (error > 1e-2) or slow
FLOAT_DUAL = "float dual + momentum"  # the dual network's float map, beside the core's setups
SETUPS = CORE_SETUPS + (FLOAT_DUAL,)
LOOP_GRASPS = 3  # per setup: the first m = 4 grasps the setup accepts


def _core_solver(problem: GraspProblem, ref, setup: str):
    """The C core's solver in ``setup`` (one of CORE_SETUPS), for the cold solves and the loop."""
    from fixedpoint.core import FixedPointSolver

    if setup == "tuned":
        return FixedPointSolver(problem, u_star=ref.state)
    network = "dual" if setup.startswith("dual") else "improved"
    return FixedPointSolver(problem, network=network, momentum=setup.endswith("momentum"))


def _tick(solver, truth) -> tuple[int, float, bool]:
    """Steps from the current state until the forces are within LOOP_TOL of ``truth`` (one step at
    a time for the first 32, then 16 at a time), the error at the end, and whether a clip or a
    rail held the last step."""
    steps, chunk = 0, 1
    while True:
        result = solver.run(chunk)
        steps += result.steps
        error = relative(result.forces, truth)
        if error <= LOOP_TOL or steps >= LOOP_STEP_CAP or result.status == "converged":
            return steps, error, result.status == "saturated"
        chunk = 1 if steps < 32 else 16


def loop_loads(problem: GraspProblem, ticks: int):
    """The control loop's loads and their optima: a load turning by 2 degrees per tick about the
    vertical, x3 at the first third of the run (the envelope's edge), x1/3 at the second, back to
    nominal at the end (ticks whose optimum the reference cannot find are left out)."""
    for tick in range(ticks):
        angle = np.radians(2.0 * tick)
        turn = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
        factor = 3.0 if ticks // 3 <= tick < ticks // 2 else 1 / 3 if 2 * ticks // 3 <= tick < 5 * ticks // 6 else 1.0
        wrench = factor * np.concatenate([turn @ problem.wrench[:3], turn @ problem.wrench[3:]])
        try:
            truth = reference_solve(problem.with_wrench(wrench))
        except ReferenceSolverError:
            continue
        if truth.success:
            yield wrench, truth.x


def control_loop(problem: GraspProblem, ref, ticks: int, setup: str = "tuned") -> dict | None:
    """The C core (``setup``: 'tuned' at the optimum, or 'improved' from the envelope, with rails)
    on ``loop_loads``: per tick the steps to LOOP_TOL, the error reached and whether the core ended
    saturated. ``setup`` 'float dual' runs the dual network's float map with momentum instead, warm
    from the last tick's duals with its momentum forgotten (as the core's gfo_set_wrench does)."""
    if setup == FLOAT_DUAL:
        return _float_dual_loop(problem, ticks)
    try:
        solver = _core_solver(problem, ref, setup)
    except ValueError:  # no tuned scheme, no format, or no design from the envelope
        return None
    solver.solve()
    steps, errors, saturated = [], [], []
    for wrench, truth in loop_loads(problem, ticks):
        solver.set_wrench(wrench)
        tick_steps, error, held = _tick(solver, truth)
        steps.append(tick_steps)
        errors.append(error)
        saturated.append(held)
    return {"steps": steps, "errors": errors, "saturated": saturated}


def _float_dual_loop(problem: GraspProblem, ticks: int) -> dict | None:
    try:
        net = dual_network(problem)
    except ProblemError:
        return None
    z, steps, errors = np.zeros(6), [], []
    for wrench, truth in loop_loads(problem, ticks):
        advance, count = DualMap(net, wrench, z, True), 0
        while True:
            error, count = relative(advance.step(), truth), count + 1
            if error <= LOOP_TOL or count >= LOOP_STEP_CAP:
                break
        z = advance.z
        steps.append(count)
        errors.append(error)
    return {"steps": steps, "errors": errors, "saturated": [False] * len(steps)}


def loop_table(results) -> list[str]:
    lines = [
        f"| model | setup | grasps | ticks | steps per tick to {LOOP_TOL:g} median / max | error max | "
        "divergences (error > 1e-2) | saturated ticks | latched (saturated to the end) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for (friction, setup), runs in results.items():
        steps = np.concatenate([r["steps"] for r in runs])
        errors = np.concatenate([r["errors"] for r in runs])
        held = [r["saturated"] for r in runs]
        latched = sum(bool(h) and h[-1] for h in held)  # still held at the last (nominal) tick
        lines.append(
            f"| {friction} | {setup} | {len(runs)} | {len(steps)} | {np.median(steps):.0f} / {steps.max():.0f} | "
            f"{np.nanmax(errors):.1e} | {int(np.sum(errors > 1e-2))} | {int(sum(map(sum, held)))} | {latched} |"
        )
    return lines


def write_tables(path: Path, text: str) -> None:
    doc = path.read_text() if path.exists() else f"# Performance\n\n{BEGIN}\n{END}\n"
    if BEGIN not in doc or END not in doc:
        doc = doc.rstrip() + f"\n\n{BEGIN}\n{END}\n"
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    path.write_text(head + BEGIN + "\n" + text + "\n" + END + tail)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a small run (m = 3, 4; 2 grasps per cell)")
    parser.add_argument("--out", default=str(ROOT / "docs" / "performance.md"), help="the document to write into")
    args = parser.parse_args(argv)
    m_values = QUICK_M_VALUES if args.quick else M_VALUES
    per_cell = QUICK_GRASPS_PER_CELL if args.quick else GRASPS_PER_CELL
    rng = np.random.default_rng(SEED)
    cells: dict = {}
    loops: dict = {}
    started = time.perf_counter()
    for friction in MODELS:
        for setup in SETUPS:
            loops[(friction, setup)] = []
        for m in m_values:
            grasps, drawn = draw_grasps(rng, friction, m, per_cell)
            rows = [grasp_row(problem, ref, i) for i, (problem, ref) in enumerate(grasps)]
            cells[(friction, m)] = (rows, drawn)
            print(f"{friction} m={m}: {len(rows)} grasps, {time.perf_counter() - started:.0f} s", file=sys.stderr)
            if m == 4 and grasps:
                for setup in SETUPS:
                    runs = (control_loop(p, r, 12 if args.quick else 60, setup) for p, r in grasps)
                    loops[(friction, setup)] += list(itertools.islice((run for run in runs if run), LOOP_GRASPS))
    text = "\n".join(
        [
            f"Seed {SEED}, {'quick run' if args.quick else 'full run'}; steps to a relative force error of "
            f"{TOL:g} from the cold start (cap {MAX_STEPS}); generated by benchmarks/convergence_benchmark.py.",
            "",
            "### Steps and setup",
            "",
            *grasp_table(cells),
            "",
            "### The C core beside Clarabel, ECOS and OSQP (cold solves, same run)",
            "",
            *peer_table(cells),
            "",
            "### The continuous-time network method (`gfonet.solve(problem, 'network')`, default network)",
            "",
            *network_method_table(cells),
            "",
            "### Control loop (m = 4; the C core tuned at the optimum, or from the envelope with rails: improved "
            "or dual, without and with the core's momentum; the dual network's float map with momentum)",
            "",
            *loop_table({k: v for k, v in loops.items() if v}),
        ]
    )
    print(text)
    write_tables(Path(args.out), text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
