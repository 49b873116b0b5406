"""The discrete-time map the C core runs, in float64, and its stable step (SPEC.md section 4).

One step of the network with per-block steps (h lam for each integrator group, as a circuit whose
x, y and z integrators have different RC would have), updating x first and then y and z from the
new x (a Gauss-Seidel sweep of forward Euler, which keeps the saddle-point dynamics stable at far
larger steps than the simultaneous update):

    x+ = x + hx * ( -Q x - q - grad_g(x) y + G' z )
    y+ = y + hy * ( max(y + g(x+), 0) - y )
    z+ = z + hz * ( -G x+ - f_ext )

With 0 < hy <= 1, y+ = (1 - hy) y + hy max(.,0) >= 0 whenever y >= 0 (Theorem 1 holds exactly).
Equilibria of the map are exactly those of equation (4), i.e. the KKT points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from circuit.network import _parts, initial_state, join_state, kkt_residuals, natural_residual, split_state
from circuit.problem import GraspProblem
from circuit.simulate import DEFAULT_TOL, SettleResult


@dataclass(frozen=True)
class DiscreteScheme:
    """Per-block steps h*lam of the x, y and z integrators."""

    step_x: float
    step_y: float
    step_z: float

    def __post_init__(self):
        for name in ("step_x", "step_y", "step_z"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
        if self.step_y > 1:
            raise ValueError(f"step_y: must be <= 1 so that y stays >= 0, got {self.step_y!r}")


def discrete_step(problem: GraspProblem, u, scheme: DiscreteScheme, wrench=None):
    """One step of the map; vectorised over leading batch axes of u."""
    wrench = problem.wrench if wrench is None else wrench
    x, y, z = split_state(problem, u)
    stationarity, _, _, _ = _parts(problem, u, wrench)
    x_new = x - scheme.step_x * stationarity
    _, projection, equilibrium, _ = _parts(problem, join_state(x_new, y, z), wrench)
    return join_state(x_new, y + scheme.step_y * projection, z - scheme.step_z * equilibrium)


def run_discrete(problem: GraspProblem, scheme: DiscreteScheme, max_steps: int = 100_000, u0=None,
                 tol: float = DEFAULT_TOL, check_every: int = 10) -> SettleResult:
    """Iterate the map until the natural residual is <= tol (checked every ``check_every``
    steps) or ``max_steps`` have run; ``time`` in the result counts steps."""
    u = initial_state(problem) if u0 is None else np.array(u0, dtype=float)
    steps = 0
    while steps < max_steps:
        for _ in range(min(check_every, max_steps - steps)):
            u = discrete_step(problem, u, scheme)
        steps = min(steps + check_every, max_steps)
        if not np.all(np.isfinite(u)):
            return SettleResult("not_settled", f"the map diverged by step {steps}: the step is too large",
                                u, steps, float("inf"), kkt_residuals(problem, np.nan_to_num(u)))
        res = float(natural_residual(problem, u))
        if res <= tol:
            return SettleResult("converged", f"settled to residual {res:.2e} in {steps} steps", u, steps, res,
                                kkt_residuals(problem, u))
    kkt = kkt_residuals(problem, u)
    return SettleResult("not_settled",
                        f"no equilibrium after {steps} steps: residual {res:.2e}, equilibrium error "
                        f"{kkt.equilibrium:.2e} (the grasp may not resist this wrench)", u, steps, res, kkt)


def linearised_map(problem: GraspProblem, u_star, scheme: DiscreteScheme):
    """Jacobian of one step at an equilibrium u*, on the active set (y*_i > 0 or g_i = 0 taken as
    active, the conservative choice)."""
    n_x, n_g = 3 * problem.m, problem.n_g
    x, y, _ = split_state(problem, u_star)
    cons = problem.constraints
    xc = x.reshape(problem.m, 3)
    k = cons.per_contact
    blocks = cons.grad(xc)
    J = np.zeros((n_g, n_x))
    for i in range(problem.m):
        J[i * k : (i + 1) * k, 3 * i : 3 * i + 3] = blocks[i]
    H = problem.Q.copy()
    curv = cons.hessian_weighted(xc, y.reshape(problem.m, k))
    for i in range(problem.m):
        H[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] += curv[i]
    g = cons.g(xc).reshape(n_g)
    active = (y > 0) | (g >= -1e-9 * problem.force_scale)
    G = problem.G
    dx = np.hstack([np.eye(n_x) - scheme.step_x * H, -scheme.step_x * J.T, scheme.step_x * G.T])
    dy = np.zeros((n_g, n_x + n_g + 6))
    dy[:, n_x : n_x + n_g] = np.eye(n_g)
    dy[active] += scheme.step_y * (J[active] @ dx)
    dy[~active, n_x : n_x + n_g] = (1 - scheme.step_y) * np.eye(n_g)[~active]
    dz = np.hstack([np.zeros((6, n_x + n_g)), np.eye(6)]) - scheme.step_z * (G @ dx)
    return np.vstack([dx, dy, dz])


def spectral_radius(problem: GraspProblem, u_star, scheme: DiscreteScheme) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(linearised_map(problem, u_star, scheme)))))


def stable_scheme(problem: GraspProblem, u_star, safety: float = 0.5) -> DiscreteScheme:
    """A safe default: steps proportional to (1/|H|, 1, 1/|G|^2) at the optimum u*, scaled by the
    largest factor that keeps the linearised map's spectral radius <= 1 (bisection), times
    ``safety``.

    H = Q + sum_i y*_i Hess g_i is the x-curvature at the optimum. The margin ``safety`` covers
    the change of curvature along a moving load's path and the transient far from u*.
    """
    x, y, _ = split_state(problem, u_star)
    cons = problem.constraints
    curv = cons.hessian_weighted(x.reshape(problem.m, 3), y.reshape(problem.m, cons.per_contact))
    h_norm = np.linalg.eigvalsh(problem.Q).max() + max(float(np.abs(curv).sum(axis=-1).max()), 0.0)
    base = np.array([1.0 / h_norm, 1.0, 1.0 / np.linalg.norm(problem.G, 2) ** 2])

    def contracting(factor):
        sx, sy, sz = factor * base
        # <= 1, not < 1: at a degenerate optimum (a contact at the vertex, all pyramid facets
        # active) the multipliers have neutral directions with eigenvalue exactly 1.
        return spectral_radius(problem, u_star, DiscreteScheme(sx, min(sy, 1.0), sz)) <= 1 + 1e-9

    lo, hi = 0.0, 2.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if contracting(mid) else (lo, mid)
    if lo == 0.0:
        raise ValueError("no stable step found for this problem")
    sx, sy, sz = safety * lo * base
    return DiscreteScheme(sx, min(sy, 1.0), sz)
