"""Momentum with adaptive restart on the dual integrators of the discrete map (docs/float_model.md,
"Momentum on the dual integrators").

The change of Fig. 1: every dual integrator (y_j and z_r) gets one delay element holding its output
of the previous step, and the x integrator and the dual integrators read the extrapolated duals

    y^ = max(y + beta_k (y - y_prev), 0),   z^ = z + beta_k (z - z_prev)

instead of y and z; the sweep itself is the plain one (``circuit.network.sweep``) run from (x, y^, z^):

    x+ = x + hx * ( -Q x - q - grad_g(x) y^ + G' z^ )
    y+ = y^ + hy * ( max(y^ + g(x+), 0) - y^ )
    z+ = z^ + hz * ( -G x+ - f_ext )

The x update is the exact minimiser of the Lagrangian for a diagonal Q: hx_i = 1 / Q~_ii for the
pyramid (a linear g), and for the paraboloid, whose y g adds the curvature 2 y_i to contact i's
tangential rows, hx_i = 1 / (Q~_ii + 2 y^_i) there (one reciprocal per contact and step). The plain
map is then projected gradient ascent on the dual function and this is Nesterov's accelerated
version of it, beta_k = (k - 1) / (k + 2) with k the step's number since the last restart, 1 for the
first (a table of constants in a port). The restart is O'Donoghue and Candes' gradient test: when
the step just taken points against the momentum, (d+ - d^)'(d+ - d) < 0 with d = (y, z), the counter
k returns to 0 (the next step has no momentum). It is the sign of a sum of products of differences,
an integer test in a port.

Fixed points are unchanged: at a fixed point d = d_prev, so d^ = d and the step is a plain step
with positive steps, whose fixed points are the KKT points (circuit.discrete). y^ >= 0 by the
clamp, so y+ >= 0 for 0 < hy <= 1 as in the plain map (Theorem 1).

The dual steps (``momentum_scheme``) come from the design alone and make the dual Hessian times the
steps <= 1, the step condition of the accelerated method: h_j = 1 / sum_l B_jl with B >= |A~ H A~'|
entrywise (A~ = [J~; G~], H = diag(1 / Q~_ii) >= the exact x steps; Gershgorin): exact for the
pyramid's constant facet rows, and for the paraboloid's rows (2 t, -mu) from the envelope's bound
on |t|. The cone, whose curvature y / |t| has no bound at the vertex, is refused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from circuit.discrete import DiscreteScheme
from circuit.friction import Paraboloid, Pyramid
from circuit.network import sweep
from circuit.preconditioning import Design
from circuit.problem import GraspProblem, ProblemError

# beta_k grows as (k - 1) / (k + 2) up to this many steps after a restart and stays there: a table
# of MOMENTUM_STEPS constants in a port, and a largest momentum below 1
MOMENTUM_STEPS = 1024


def momentum(k: np.ndarray) -> np.ndarray:
    """beta_k = (k - 1) / (k + 2) for the k-th step since the last restart (0 for k <= 1), held at
    k = MOMENTUM_STEPS."""
    k = np.minimum(np.asarray(k, dtype=float), MOMENTUM_STEPS)
    return np.maximum(k - 1, 0) / (k + 2)


@dataclass(frozen=True)
class AcceleratedScheme:
    """The steps ``scheme`` with momentum on the dual integrators and the gradient restart (module
    docstring); ``curvature`` (the paraboloid) divides each x step by 1 + 2 hx_i y^_i on the
    contact's tangential rows, so that hx_i = 1 / (Q~_ii + 2 y^_i) for hx_i = 1 / Q~_ii."""

    scheme: DiscreteScheme
    curvature: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.scheme, DiscreteScheme):
            raise TypeError(f"scheme: expected a DiscreteScheme, got {type(self.scheme).__name__}")

    def stepper(self, problem: GraspProblem, u0: np.ndarray, wrench=None) -> Callable[[np.ndarray], np.ndarray]:
        """A function u -> u+ that holds the delay elements (the previous duals and the steps since
        the last restart), started at u0 with no momentum; vectorised over leading batch axes."""
        return MomentumMap(problem, self, u0, wrench).step


class MomentumMap:
    """The accelerated map's state: the delay elements d_prev and the counter k per batch row;
    ``restarts`` counts the restarts so far (all rows)."""

    def __init__(self, problem: GraspProblem, scheme: AcceleratedScheme, u0, wrench=None):
        if scheme.curvature and not isinstance(problem.friction, Paraboloid):
            raise ProblemError(
                f"friction: the curvature-matched x step is the paraboloid's, not {problem.friction.name!r}"
            )
        self.problem = problem
        self.wrench = problem.wrench if wrench is None else wrench
        self.steps = scheme.scheme.per_integrator(problem)
        self.curvature = scheme.curvature
        self.n_x = 3 * problem.m
        self.dual_prev = np.array(u0[..., self.n_x :], dtype=float)
        self.since_restart = np.zeros(np.shape(u0)[:-1])
        self.restarts = 0

    def _x_steps(self, y_hat: np.ndarray) -> np.ndarray:
        hx = self.steps[0]
        if not self.curvature:
            return hx
        # the paraboloid has one multiplier per contact, acting on the contact's two tangential rows
        tangential = np.repeat(y_hat, 3, axis=-1) * np.tile([2.0, 2.0, 0.0], self.problem.m)
        return hx / (1 + hx * tangential)

    def step(self, u: np.ndarray) -> np.ndarray:
        n_x, n_g = self.n_x, self.problem.n_g
        dual = u[..., n_x:]
        beta = momentum(self.since_restart + 1)[..., None]
        hat = dual + beta * (dual - self.dual_prev)
        hat[..., :n_g] = np.maximum(hat[..., :n_g], 0.0)
        _, hy, hz = self.steps
        hx = self._x_steps(hat[..., :n_g])
        new = sweep(self.problem, np.concatenate([u[..., :n_x], hat], axis=-1), hx, hy, hz, self.wrench)[0]
        dual_new = new[..., n_x:]
        against = np.sum((dual_new - hat) * (dual_new - dual), axis=-1) < 0
        self.restarts += int(np.sum(against))
        self.since_restart = np.where(against, 0, self.since_restart + 1)
        self.dual_prev = dual.copy()  # a delay element holds a value, not a view of u
        return new


# --- the steps, from the design alone ------------------------------------------------------------
def _constraint_rows(eq: GraspProblem, tangential: np.ndarray) -> tuple[np.ndarray, bool]:
    """J~ (n_g, 3m) and whether it is exact: the pyramid's facet rows are constant; the paraboloid's
    (2 t, -mu) are bounded entrywise by (2 t_max, 2 t_max, mu) with |t_i| <= ``tangential``.
    Raises ProblemError for the cone."""
    m, friction = eq.m, eq.friction
    if isinstance(friction, Pyramid):
        k = friction.facets
        angles = 2 * np.pi * np.arange(k) / k
        mu = np.repeat((eq.mu * np.cos(np.pi / k))[:, None], k, axis=1)
        rows = np.stack([np.broadcast_to(np.cos(angles), (m, k)), np.broadcast_to(np.sin(angles), (m, k)), -mu], -1)
    elif isinstance(friction, Paraboloid):
        rows = np.stack([2 * tangential, 2 * tangential, eq.mu], axis=-1)[:, None, :]
    else:
        raise ProblemError(
            f"friction: momentum on the dual integrators needs the pyramid or the paraboloid, not {friction.name!r} "
            "(the cone's curvature y / |t| has no bound at its vertex)"
        )
    per_contact = rows.shape[1]
    J = np.zeros((m, per_contact, m, 3))
    J[np.arange(m), :, np.arange(m), :] = rows
    return J.reshape(m * per_contact, 3 * m), isinstance(friction, Pyramid)


def dual_hessian_bound(eq: GraspProblem, hx: np.ndarray, tangential: np.ndarray) -> np.ndarray:
    """B >= |A~ H A~'| entrywise for every x with |t_i| <= ``tangential``, A~ = [J~; G~],
    H = diag(hx): exact for the pyramid, |A~| H |A~|' with ``_constraint_rows``' bound otherwise."""
    J, exact = _constraint_rows(eq, tangential)
    A = np.vstack([J, eq.G])
    return np.abs((A * hx) @ A.T) if exact else (np.abs(A) * hx) @ np.abs(A).T


def momentum_scheme(made: Design) -> DiscreteScheme:
    """Steps for the accelerated map from the design alone: hx_i = 1 / sum_j |Q~_ij| (1 / Q~_ii,
    the exact x update, for a diagonal Q; the paraboloid's curvature is added per step) and for
    every dual row h_j = 1 / sum_l B_jl (``dual_hessian_bound``; Gershgorin: the dual Hessian times
    the steps then has eigenvalues <= 1, the step condition of the accelerated method), hy capped
    at 1. Raises ProblemError for the cone."""
    eq = made.problem
    hx = 1.0 / np.abs(eq.Q).sum(axis=1)
    bound = dual_hessian_bound(eq, hx, made.bounds.tangential / made.preconditioner.contact_scale)
    h = 1.0 / bound.sum(axis=1)
    return DiscreteScheme(hx, np.minimum(h[: eq.n_g], 1.0), h[eq.n_g :])


def accelerated(made: Design) -> AcceleratedScheme:
    """The accelerated map of a design (``momentum_scheme``'s steps; the curvature-matched x step
    for the paraboloid)."""
    return AcceleratedScheme(momentum_scheme(made), curvature=isinstance(made.problem.friction, Paraboloid))
