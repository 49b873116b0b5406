"""The discrete-time map the C core runs, in float64, and its stable step (docs/mathematics.md section 5).

One step of the network with per-integrator steps (h lam for each integrator, as a circuit whose
integrators have different RC would have; a number per group is the special case), updating x first and then y and z from the
new x (a Gauss-Seidel sweep of forward Euler, which keeps the saddle-point dynamics stable at far
larger steps than the simultaneous update):

    x+ = x + hx * ( -Q x - q - grad_g(x) y + G' z )
    y+ = y + hy * ( max(y + g(x+), 0) - y )
    z+ = z + hz * ( -G x+ - f_ext )

With 0 < hy <= 1, y+ = (1 - hy) y + hy max(.,0) >= 0 whenever y >= 0 (Theorem 1 holds exactly).
Equilibria of the map are exactly those of equation (4), i.e. the KKT points.

The step rule (``choose_scheme`` / ``stable_scheme``) scales each integrator's step by its own
loop gain at the optimum (Jacobi scaling) and picks, among a few overall factors, the one that
settles the map fastest from the cold start, with a margin ``SAFETY``. On the paper's example it
reaches a relative force error of 1e-6 in about 150 steps (paraboloid) and 270 (pyramid:20).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from circuit import limits
from circuit.errors import InputTypeError
from circuit.friction import dense_gradient
from circuit.network import initial_state, kkt_residuals, natural_residual, split_state, sweep
from circuit.problem import GraspProblem
from circuit.simulate import DEFAULT_TOL, SettleResult

DEFAULT_MAX_STEPS = 100_000  # run_discrete's step budget

if TYPE_CHECKING:
    from circuit.acceleration import AcceleratedScheme


@dataclass(frozen=True)
class DiscreteScheme:
    """Steps h*lam of the x, y and z integrators: each a number (one time constant for the whole
    group) or an array with one step per integrator (3m, n_g and 6 values)."""

    step_x: float | np.ndarray
    step_y: float | np.ndarray
    step_z: float | np.ndarray

    def __post_init__(self):
        for name in ("step_x", "step_y", "step_z"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim > 1 or value.size == 0:
                raise ValueError(f"{name}: expected a number or a 1-D array of steps, got shape {value.shape}")
            if not (np.all(np.isfinite(value)) and np.all(value > 0)):
                raise ValueError(f"{name}: every step must be a finite number > 0, got {value!r}")
            object.__setattr__(self, name, float(value) if value.ndim == 0 else value)
        if np.any(np.asarray(self.step_y) > 1):
            raise ValueError(f"step_y: must be <= 1 so that y stays >= 0, got {self.step_y!r}")

    def per_integrator(self, problem: GraspProblem):
        """The steps as three arrays of lengths 3m, n_g and 6 (checked against the problem)."""
        out = []
        for name, size in (("step_x", 3 * problem.m), ("step_y", problem.n_g), ("step_z", 6)):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim == 1 and value.shape != (size,):
                raise ValueError(f"{name}: expected {size} steps for this problem, got {value.shape[0]}")
            out.append(np.broadcast_to(value, (size,)).copy())
        return tuple(out)

    def stepper(self, problem: GraspProblem, u0=None, wrench=None):
        """A function u -> u+ (one step of the map; the plain map holds no memory, u0 is unused)."""
        return lambda u: discrete_step(problem, u, self, wrench)


def discrete_step(problem: GraspProblem, u, scheme: DiscreteScheme, wrench=None):
    """One step of the map; vectorised over leading batch axes of u."""
    wrench = problem.wrench if wrench is None else wrench
    return sweep(problem, u, scheme.step_x, scheme.step_y, scheme.step_z, wrench)[0]


def _check_run_arguments(problem, scheme, max_steps, tol, check_every) -> None:
    if not isinstance(problem, GraspProblem):
        raise InputTypeError(f"problem: expected a circuit.problem.GraspProblem, got {type(problem).__name__}")
    from circuit.acceleration import AcceleratedScheme  # it builds on this module

    if not isinstance(scheme, (DiscreteScheme, AcceleratedScheme)):
        raise InputTypeError(f"scheme: expected a DiscreteScheme or an AcceleratedScheme, got {type(scheme).__name__}")
    limits.positive_count(max_steps, "max_steps", limits.MAX_STEPS)
    limits.positive_count(check_every, "check_every", limits.MAX_STEPS)
    limits.positive_real(tol, "tol")


def run_discrete(
    problem: GraspProblem,
    scheme: DiscreteScheme | AcceleratedScheme,
    max_steps: int = DEFAULT_MAX_STEPS,
    u0=None,
    tol: float = DEFAULT_TOL,
    check_every: int = 10,
) -> SettleResult:
    """Iterate the map until the natural residual is <= tol (checked every ``check_every``
    steps) or ``max_steps`` have run; ``time`` in the result counts steps. An AcceleratedScheme
    runs the map with dual momentum (circuit.acceleration), started with none."""
    _check_run_arguments(problem, scheme, max_steps, tol, check_every)
    u = initial_state(problem) if u0 is None else limits.real_array(u0, (problem.state_size,), "u0")
    advance = scheme.stepper(problem, u)
    steps = 0
    while steps < max_steps:
        checked = u
        with np.errstate(over="ignore", invalid="ignore"):  # a run-away is caught below
            for _ in range(min(check_every, max_steps - steps)):
                u = advance(u)
            res = float(natural_residual(problem, u))
        if not (np.all(np.isfinite(u)) and np.isfinite(res)):  # a state past 1e154 has no finite residual
            # report the last state that was checked finite, never inf or NaN
            return SettleResult(
                "not_settled",
                f"the map diverged within steps {steps + 1} to "
                f"{min(steps + check_every, max_steps)}: the step is too large",
                checked,
                steps,
                float("inf"),
                kkt_residuals(problem, checked),
            )
        steps = min(steps + check_every, max_steps)
        if res <= tol:
            return SettleResult(
                "converged", f"settled to residual {res:.2e} in {steps} steps", u, steps, res, kkt_residuals(problem, u)
            )
    kkt = kkt_residuals(problem, u)
    return SettleResult(
        "not_settled",
        f"no equilibrium after {steps} steps: residual {res:.2e}, equilibrium error "
        f"{kkt.equilibrium:.2e} (the grasp may not resist this wrench)",
        u,
        steps,
        res,
        kkt,
    )


def _linearisation(problem: GraspProblem, u_star):
    """At an equilibrium u*: the x-curvature H = Q + sum y*_i Hess g_i (3m x 3m), the constraint
    Jacobian J (n_g x 3m) and the active set (y*_i > 0 or g_i = 0, the conservative choice)."""
    x, y, _ = split_state(problem, u_star)
    cons = problem.constraints
    xc = x.reshape(problem.m, 3)
    k = cons.per_contact
    J = dense_gradient(cons.grad(xc)).T
    H = problem.Q.copy()
    curv = cons.hessian_weighted(xc, y.reshape(problem.m, k))
    for i in range(problem.m):
        H[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] += curv[i]
    g = cons.g(xc).reshape(problem.n_g)
    active = (y > 0) | (g >= -1e-9 * problem.force_scale)
    return H, J, active


def linearised_map(problem: GraspProblem, u_star, scheme: DiscreteScheme, active_only: bool = False):
    """Jacobian of one step at an equilibrium u*.

    An inactive multiplier only decays, y+ = (1 - hy) y, and nothing feeds back into it, so its row
    holds only the diagonal entry 1 - hy: the Jacobian is block triangular and ``active_only=True``
    drops those rows and columns (the remaining eigenvalues are the same) to keep it small.
    """
    n_x, n_g = 3 * problem.m, problem.n_g
    H, J, active = _linearisation(problem, u_star)
    hx, hy, hz = scheme.per_integrator(problem)
    G = problem.G
    dx = np.hstack([np.eye(n_x) - hx[:, None] * H, -hx[:, None] * J.T, hx[:, None] * G.T])
    dy = np.zeros((n_g, n_x + n_g + 6))
    dy[:, n_x : n_x + n_g] = np.eye(n_g)
    dy[active] += hy[active, None] * (J[active] @ dx)
    dy[~active, n_x : n_x + n_g] = ((1 - hy)[:, None] * np.eye(n_g))[~active]
    dz = np.hstack([np.zeros((6, n_x + n_g)), np.eye(6)]) - hz[:, None] * (G @ dx)
    full = np.vstack([dx, dy, dz])
    if not active_only:
        return full
    keep = np.concatenate([np.ones(n_x, bool), active, np.ones(6, bool)])
    return full[np.ix_(keep, keep)]


def spectral_radius(problem: GraspProblem, u_star, scheme: DiscreteScheme) -> float:
    """Largest |eigenvalue| of the linearised map at u* (< 1: locally convergent)."""
    _, _, active = _linearisation(problem, u_star)
    reduced = linearised_map(problem, u_star, scheme, active_only=True)
    inactive = 1 - scheme.per_integrator(problem)[1][~active]
    return float(max(np.max(np.abs(np.linalg.eigvals(reduced))), np.max(np.abs(inactive), initial=0.0)))


MAX_DUAL_STEP = 16.0  # the largest z step the rule gives
# margin on the chosen steps: the rule is tuned on the cold start, and states far from it (a
# random start, a jump in the load) can see larger constraint gradients (the cone's t/|t| away
# from its vertex), which the full steps do not always survive
SAFETY = 0.75

# Candidate (x factor, dual factor) pairs of the step rule, fastest-looking first.
_STEP_FACTORS = tuple((a, b) for a in (0.5, 0.25, 0.125) for b in (1.0, 0.5, 0.25))


def jacobi_scheme(problem: GraspProblem, u_star, x_factor: float, dual_factor: float) -> DiscreteScheme:
    """Per-integrator steps from the diagonals of the linearisation at u* (Jacobi scaling):

        hx_i = x_factor / H_ii,   hz_r = dual_factor / S_rr,   hy_j = min(1, dual_factor / S_jj)

    with S = A diag(hx) A' for the dual rows A = [J; G]: each integrator gets a time constant
    matched to its own loop gain, as a circuit designer would choose each RC."""
    H, J, _ = _linearisation(problem, u_star)
    hx = x_factor / np.diag(H)
    s_z = np.einsum("rc,c,rc->r", problem.G, hx, problem.G)
    s_y = np.einsum("rc,c,rc->r", J, hx, J)
    # a (nearly) zero row of G, a torque the contacts can hardly produce, has (almost) no loop
    # gain: cap its step, as a large one would only amplify rounding
    s_z = np.maximum(s_z, dual_factor / MAX_DUAL_STEP)
    s_y = np.maximum(s_y, dual_factor)
    return DiscreteScheme(hx, np.minimum(1.0, dual_factor / s_y), dual_factor / s_z)


@dataclass(frozen=True)
class SchemeChoice:
    """The scheme the step rule chose, the steps it took to settle the float map from the cold
    start (None if it did not settle within the budget), and the largest |signal| on the way:
    states, stationarity and equilibrium residuals, constraint values and y + g (the values a
    fixed-point core must hold)."""

    scheme: DiscreteScheme
    steps: int | None
    peak: float


class NoStableScheme(ValueError):
    """No candidate of the step rule settles the float map within the peak limit;
    ``smallest_peak`` is the smallest peak at which a candidate passed the limit (inf if every
    candidate diverged instead)."""

    def __init__(self, message: str, smallest_peak: float):
        super().__init__(message)
        self.smallest_peak = smallest_peak


def choose_scheme(
    problem: GraspProblem,
    u_star,
    safety: float = SAFETY,
    tol: float = 1e-9,
    max_steps: int = 5000,
    peak_limit: float = np.inf,
) -> SchemeChoice:
    """The step rule: of the Jacobi-scaled schemes (``jacobi_scheme``) for a few factor pairs
    whose linearisation at u* is stable (spectral radius <= 1; = 1 allowed for the neutral
    multiplier directions of a degenerate optimum), the one that first settles the float map
    from the cold start to natural residual ``tol``, all candidates run side by side (if none
    settles within ``max_steps``, the one with the smallest residual by then). A candidate whose
    signals leave ``peak_limit`` (or diverge) drops out. Every step is multiplied by ``safety``
    (<= 1), a margin for loads other than this problem's.

    Raises NoStableScheme (a ValueError) if every candidate drops out."""
    if not (0 < safety <= 1):
        raise ValueError(f"safety: must be in (0, 1], got {safety!r}")
    candidates = [jacobi_scheme(problem, u_star, a * safety, b * safety) for a, b in _STEP_FACTORS]
    candidates = [c for c in candidates if spectral_radius(problem, u_star, c) <= 1 + 1e-9]
    over_limit = np.full(len(candidates), np.inf)  # peak of each candidate when it passed the limit
    if candidates:
        hx, hy, hz = (np.stack(parts) for parts in zip(*(c.per_integrator(problem) for c in candidates)))
        u = np.zeros((len(candidates), problem.state_size))
        peak = np.full(len(candidates), float(np.abs(problem.wrench).max()))
        n_x, n_g = 3 * problem.m, problem.n_g
        alive = np.ones(len(candidates), bool)
        with np.errstate(all="ignore"):
            for step in range(1, max_steps + 1):
                y = u[:, n_x : n_x + n_g]
                u, stationarity, equilibrium, g = sweep(problem, u, hx, hy, hz, problem.wrench)
                signals = np.concatenate([u, stationarity, equilibrium, g, y + g], axis=1)
                peak = np.maximum(peak, np.max(np.abs(signals), axis=1))
                passed = alive & np.isfinite(peak) & (peak > peak_limit)
                over_limit[passed] = peak[passed]
                alive &= np.isfinite(peak) & (peak <= peak_limit)
                if not alive.any():
                    break
                if step % 5 and step < max_steps:
                    continue  # the residual costs as much as a step: look every fifth
                residual = np.where(alive, natural_residual(problem, u), np.inf)
                settled = np.nonzero(residual <= tol)[0]
                if settled.size:
                    best = int(settled[0])
                    return SchemeChoice(candidates[best], step, float(peak[best]))
            else:
                start = natural_residual(problem, initial_state(problem))
                if np.min(residual) < start:
                    best = int(np.argmin(residual))
                    return SchemeChoice(candidates[best], None, float(peak[best]))
    smallest_peak = float(np.min(over_limit, initial=np.inf))
    if np.isfinite(smallest_peak):
        raise NoStableScheme(
            f"no stable step found within the peak limit {peak_limit:.4g}: the smallest "
            f"transient peak of a stable candidate is {smallest_peak:.4g}",
            smallest_peak,
        )
    raise NoStableScheme(
        "no stable step found: every candidate scheme diverges from the cold start (for the "
        "paraboloid, a load whose multipliers y* are large: its g = |t|^2 - mu n outgrows the "
        "linearisation in the transient; the pyramid model has no such limit)",
        np.inf,
    )


def stable_scheme(
    problem: GraspProblem, u_star, safety: float = SAFETY, tol: float = 1e-9, max_steps: int = 5000
) -> DiscreteScheme:
    """The scheme of ``choose_scheme`` (the step rule)."""
    return choose_scheme(problem, u_star, safety, tol, max_steps).scheme
