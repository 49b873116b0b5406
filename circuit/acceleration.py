"""Momentum with adaptive restart on the dual integrators of the discrete map (docs/float_model.md,
"Momentum on the dual integrators").

The change of Fig. 1: every dual integrator (y_j and z_r) gets one delay element holding its output
of the previous step, and the x integrator and the dual integrators read the extrapolated duals

    y^ = max(y + beta_k (y - y_prev), 0),   z^ = z + beta_k (z - z_prev)

instead of y and z; the sweep itself is the plain one (``circuit.network.sweep``) run from (x, y^, z^):

    x+ = x + hx * ( -Q x - q - grad_g(x) y^ + G' z^ )
    y+ = y^ + hy * ( max(y^ + g(x+), 0) - y^ )
    z+ = z^ + hz * ( -G x+ - f_ext )

With the exact x update (hx_i = 1 / Q~_ii, a diagonal Q and a linear g: the pyramid) the plain map
is projected gradient ascent on the dual function and this is Nesterov's accelerated version of it,
beta_k = (k - 1) / (k + 2) with k the steps since the last restart (a table of constants in a port).
The restart is O'Donoghue and Candes' gradient test: when the step just taken points against the
momentum, (d+ - d^)'(d+ - d) < 0 with d = (y, z), the counter k returns to 0 (the next step has no
momentum). It is the sign of a sum of products of differences, an integer test in a port.

Fixed points are unchanged: at a fixed point d = d_prev, so d^ = d and the step is the plain map's,
whose fixed points are the KKT points (circuit.discrete). y^ >= 0 by the clamp, so y+ >= 0 for
0 < hy <= 1 as in the plain map (Theorem 1).

The steps (``momentum_scheme``) come from the design alone: the exact x update (the design's hx with
its factor a set to 1) and dual steps that make the dual Hessian times the steps <= 1, the step
condition of the accelerated method: h_j = 1 / sum_l |A~ H A~'|_jl (A~ = [J~; G~], Gershgorin).
Only the pyramid has a constant J~ and an exact x update; the paraboloid and the cone are refused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from circuit.discrete import DiscreteScheme
from circuit.friction import Pyramid
from circuit.network import sweep
from circuit.preconditioning import STEP_FACTORS, Design
from circuit.problem import GraspProblem, ProblemError

# beta_k grows as (k - 1) / (k + 2) up to this many steps after a restart and stays there: a table
# of MOMENTUM_STEPS constants in a port, and a largest momentum below 1
MOMENTUM_STEPS = 1024


def momentum(k: np.ndarray) -> np.ndarray:
    """beta_k = (k - 1) / (k + 2) for k >= 1 steps since the last restart (0 at k <= 1), held at
    k = MOMENTUM_STEPS."""
    k = np.minimum(np.asarray(k, dtype=float), MOMENTUM_STEPS)
    return np.maximum(k - 1, 0) / (k + 2)


@dataclass(frozen=True)
class AcceleratedScheme:
    """The plain map's steps ``scheme`` with momentum on the dual integrators and the gradient
    restart (module docstring)."""

    scheme: DiscreteScheme

    def __post_init__(self) -> None:
        if not isinstance(self.scheme, DiscreteScheme):
            raise TypeError(f"scheme: expected a DiscreteScheme, got {type(self.scheme).__name__}")

    def stepper(self, problem: GraspProblem, u0: np.ndarray, wrench=None) -> Callable[[np.ndarray], np.ndarray]:
        """A function u -> u+ that holds the delay elements (the previous duals and the steps since
        the last restart), started at u0 with no momentum; vectorised over leading batch axes."""
        return MomentumMap(problem, self.scheme, u0, wrench).step


class MomentumMap:
    """The accelerated map's state: the delay elements d_prev and the counter k per batch row;
    ``restarts`` counts the restarts so far (all rows)."""

    def __init__(self, problem: GraspProblem, scheme: DiscreteScheme, u0, wrench=None):
        self.problem = problem
        self.wrench = problem.wrench if wrench is None else wrench
        self.steps = scheme.per_integrator(problem)
        self.n_x = 3 * problem.m
        self.dual_prev = np.array(u0[..., self.n_x :], dtype=float)
        self.since_restart = np.zeros(np.shape(u0)[:-1])
        self.restarts = 0

    def step(self, u: np.ndarray) -> np.ndarray:
        n_x, n_g = self.n_x, self.problem.n_g
        dual = u[..., n_x:]
        beta = momentum(self.since_restart + 1)[..., None]
        hat = dual + beta * (dual - self.dual_prev)
        hat[..., :n_g] = np.maximum(hat[..., :n_g], 0.0)
        hx, hy, hz = self.steps
        new = sweep(self.problem, np.concatenate([u[..., :n_x], hat], axis=-1), hx, hy, hz, self.wrench)[0]
        dual_new = new[..., n_x:]
        against = np.sum((dual_new - hat) * (dual_new - dual), axis=-1) < 0
        self.restarts += int(np.sum(against))
        self.since_restart = np.where(against, 0, self.since_restart + 1)
        self.dual_prev = dual
        return new


# --- the steps, from the design alone ------------------------------------------------------------
def dual_hessian(eq: GraspProblem, hx: np.ndarray) -> np.ndarray:
    """A~ H A~' (n_g + 6 square), A~ = [J~; G~] the pyramid's facet rows (constant) over G~,
    H = diag(hx)."""
    m, k = eq.m, eq.friction.facets
    angles = 2 * np.pi * np.arange(k) / k
    mu = np.repeat((eq.mu * np.cos(np.pi / k))[:, None], k, axis=1)
    rows = np.stack([np.broadcast_to(np.cos(angles), (m, k)), np.broadcast_to(np.sin(angles), (m, k)), -mu], -1)
    J = np.zeros((m, k, m, 3))
    J[np.arange(m), :, np.arange(m), :] = rows
    A = np.vstack([J.reshape(m * k, 3 * m), eq.G])
    return (A * hx) @ A.T


def momentum_scheme(made: Design) -> DiscreteScheme:
    """Steps for the accelerated map of a pyramid design, from the design alone: hx the design's with
    its factor a set to 1 (the exact x update for a diagonal Q), and for every dual row
    h_j = 1 / sum_l |A~ H A~'|_jl (Gershgorin: the dual Hessian times the steps then has
    eigenvalues <= 1, the step condition of the accelerated method), hy capped at 1.

    Raises ProblemError for the paraboloid and the cone: their g is not linear, the x update is
    not the exact minimiser, and the x integrator lagging behind the extrapolated duals was
    measured to cycle (docs/float_model.md)."""
    eq = made.problem
    if not isinstance(eq.friction, Pyramid):
        raise ProblemError(
            f"friction: momentum on the dual integrators needs the pyramid model (a linear g), not {eq.friction.name!r}"
        )
    hx = made.steps[0] / STEP_FACTORS["pyramid"][0]
    h = 1.0 / np.abs(dual_hessian(eq, hx)).sum(axis=1)
    return DiscreteScheme(hx, np.minimum(h[: eq.n_g], 1.0), h[eq.n_g :])


def accelerated(made: Design) -> AcceleratedScheme:
    """The accelerated map of a design (``momentum_scheme``'s steps)."""
    return AcceleratedScheme(momentum_scheme(made))
