"""Momentum with adaptive restart on the dual integrators of the discrete map (docs/float_model.md,
"Momentum on the dual integrators").

The change of Fig. 1: every dual integrator (y_j and z_r) gets one delay element holding its output
of the previous step, and the x integrator and the dual integrators read the extrapolated duals

    y^ = max(y + beta_k (y - y_prev), 0),   z^ = z + beta_k (z - z_prev)

instead of y and z; the sweep is the plain one (``circuit.network.sweep``) run from (x, y^, z^):

    x+ = x + hx * ( -Q x - q - grad_g(x) y^ + G' z^ )
    y+ = y^ + hy * ( max(y^ + g(x+), 0) - y^ )
    z+ = z^ + hz * ( -G x+ - f_ext )

with steps set from the state at every step:

- hx_i = 1 / (sum_j |Q~_ij| + c_i), c_i the diagonal of the curvature of y^' g (0 for the pyramid,
  2 y^_i on the paraboloid's tangential rows): the exact minimiser of the Lagrangian for a diagonal
  Q, so that the plain map is projected gradient ascent on the dual function and this one is
  Nesterov's accelerated version of it;
- h_j = 1 / sum_l |A H A'|_jl (A = [J(x+); G], H = diag(hx)) over the multiplier rows that move in
  this step (y^_j > 0 or y^_j + g_j(x+) > 0; the others stay at 0 whatever their step) and row j
  itself: by Gershgorin the dual Hessian of this step times the steps is <= 1, the step condition
  of the accelerated method; hy capped at 1.

beta_k = (k - 1) / (k + 2) with k the step's number since the last restart, 1 for the first (a table
of constants in a port). The restart is O'Donoghue and Candes' gradient test: when the step just
taken points against the momentum, (d+ - d^)'(d+ - d) < 0 with d = (y, z), the counter k returns to
0 (the next step has no momentum). It is the sign of a sum of products of differences, an integer
test in a port; the steps cost one reciprocal per contact (paraboloid) and per dual row and step.

Constant steps (``accelerated(made, constant=True)``, the fixed-point core's momentum): for the
pyramid the gradients J are constant and the curvature is 0, so the x steps need no state, and
the dual steps taken over all the multiplier rows (not only the moving ones) for the x steps used
are constants that keep D^1/2 A H A' D^1/2 <= 1 at every state; the step is then the plain sweep
with steps (hx, hy, hz) run from (x, y^, z^), which a port runs with the plain map's weights. The x
steps are CONSTANT_X_FACTOR times the exact ones 1 / sum_j |Q~_ij|: each step moves x half-way to
the minimiser of the Lagrangian, and the dual steps (computed for these x steps) double. This has
no proof of the accelerated rate (the exact x step has: Nesterov on the dual function), but it is
what measured best (docs/float_model.md, "Constant steps"). The paraboloid has no such constants
that work: see ``constant_steps``.

Fixed points are unchanged: at a fixed point d = d_prev, so d^ = d and the step is a plain step
with positive steps, whose fixed points are the KKT points (circuit.discrete). y^ >= 0 by the
clamp, so y+ >= 0 as hy <= 1 (Theorem 1). The cone, whose curvature y / |t| has no bound at its
vertex, is refused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from circuit.discrete import MAX_DUAL_STEP, DiscreteScheme
from circuit.friction import Paraboloid, Pyramid
from circuit.network import sweep
from circuit.preconditioning import Design
from circuit.problem import GraspProblem, ProblemError

# beta_k grows as (k - 1) / (k + 2) up to this many steps after a restart and stays there, a largest
# momentum below 1. On four hard pyramid grasps of the benchmark a hold at 1,024 left them unsettled
# after 20,000 steps, where 4,096 and no hold at all settle them in 8,000 to 11,500 (the others do
# not change). A port can hold beta_k in a coarse table: it changes slowly once k is large.
MOMENTUM_STEPS = 4096

# The constant-step map's x steps as a share of the exact ones 1 / sum_j |Q~_ij|. On the 24
# pyramid:20 benchmark grasps of docs/float_model.md (seed 2026, m = 4, 8, 16) half the exact step
# takes 15 to 35 % fewer float steps than the exact one on every grasp, and in Q7.24 it ends 3 to 8
# times nearer the optimum (median force errors); a quarter diverges on some.
CONSTANT_X_FACTOR = 0.5


def momentum(k: np.ndarray) -> np.ndarray:
    """beta_k = (k - 1) / (k + 2) for the k-th step since the last restart (0 for k <= 1), held at
    k = MOMENTUM_STEPS."""
    k = np.minimum(np.asarray(k, dtype=float), MOMENTUM_STEPS)
    return np.maximum(k - 1, 0) / (k + 2)


@dataclass(frozen=True)
class AcceleratedScheme:
    """The map with momentum on the dual integrators and the gradient restart (module docstring):
    ``step_x`` the x steps without the friction term, 1 / sum_j |Q~_ij| (3m,); every step divides
    them by 1 + step_x * (the curvature of y^' g at x) and takes the dual steps from the state
    (``MomentumMap.dual_steps``). With ``dual_steps`` = (hy, hz) given, every step is instead the
    plain sweep with the constant steps (step_x, hy, hz) (``constant_steps``, the fixed-point
    core's momentum)."""

    step_x: np.ndarray
    dual_steps: tuple[np.ndarray, np.ndarray] | None = None

    def __post_init__(self) -> None:
        value = np.asarray(self.step_x, dtype=float)
        if value.ndim != 1 or not (np.all(np.isfinite(value)) and np.all(value > 0)):
            raise ValueError(f"step_x: expected a 1-D array of finite steps > 0, got {self.step_x!r}")
        object.__setattr__(self, "step_x", value)
        if self.dual_steps is not None:
            checked = DiscreteScheme(value, *self.dual_steps)  # finite steps > 0, hy <= 1
            object.__setattr__(self, "dual_steps", (np.asarray(checked.step_y), np.asarray(checked.step_z)))

    @property
    def constant(self) -> DiscreteScheme | None:
        """The constant steps (hx, hy, hz) as a plain scheme, None for the state-dependent ones."""
        return None if self.dual_steps is None else DiscreteScheme(self.step_x, *self.dual_steps)

    def stepper(self, problem: GraspProblem, u0: np.ndarray, wrench=None) -> Callable[[np.ndarray], np.ndarray]:
        """A function u -> u+ that holds the delay elements (the previous duals and the steps since
        the last restart), started at u0 with no momentum; vectorised over leading batch axes."""
        return MomentumMap(problem, self, u0, wrench).step


class MomentumMap:
    """The accelerated map's state: the delay elements d_prev and the counter k per batch row;
    ``restarts`` counts the restarts so far (all rows)."""

    def __init__(self, problem: GraspProblem, scheme: AcceleratedScheme, u0, wrench=None):
        if not isinstance(problem.friction, (Pyramid, Paraboloid)):
            raise ProblemError(
                f"friction: momentum on the dual integrators needs the pyramid or the paraboloid, not "
                f"{problem.friction.name!r} (the cone's curvature y / |t| has no bound at its vertex)"
            )
        if np.shape(scheme.step_x) != (3 * problem.m,):
            raise ValueError(f"step_x: expected {3 * problem.m} steps for this problem, got {np.size(scheme.step_x)}")
        self.problem = problem
        self.wrench = problem.wrench if wrench is None else wrench
        self.step_x = scheme.step_x
        self.constant = None if scheme.constant is None else scheme.constant.per_integrator(problem)
        self.n_x = 3 * problem.m
        self.dual_prev = np.array(u0[..., self.n_x :], dtype=float)
        self.since_restart = np.zeros(np.shape(u0)[:-1])
        self.restarts = 0

    def x_steps(self, x: np.ndarray, y_hat: np.ndarray) -> np.ndarray:
        """hx for the step from forces x with extrapolated multipliers y^: step_x divided by
        1 + step_x * (the diagonal of the curvature of y^' g at x), the exact x update for a
        diagonal Q (the paraboloid's curvature is 2 y^_i on contact i's tangential rows)."""
        m, k = self.problem.m, self.problem.constraints.per_contact
        xc = x.reshape(x.shape[:-1] + (m, 3))
        curvature = self.problem.constraints.hessian_weighted(xc, y_hat.reshape(y_hat.shape[:-1] + (m, k)))
        return self.step_x / (1 + self.step_x * np.diagonal(curvature, axis1=-2, axis2=-1).reshape(x.shape))

    def dual_steps(self, x_new: np.ndarray, hx: np.ndarray, y_hat: np.ndarray, g_new: np.ndarray):
        """(hy, hz) for the dual update from the new forces x+ (g_new = g(x+)): 1 / the Gershgorin
        row sum of |A H A'|, A = [J(x+); G], H = diag(hx), over the multiplier rows that move in this
        step (y^_j > 0 or y^_j + g_j(x+) > 0: the others stay at 0 whatever their step) and each row
        itself; hy capped at 1."""
        m, k = self.problem.m, self.problem.constraints.per_contact
        J = self.problem.constraints.grad(x_new.reshape(x_new.shape[:-1] + (m, 3)))  # (..., m, k, 3)
        moving = (y_hat > 0) | (y_hat + g_new > 0)
        return gershgorin_steps(self.problem, J, hx, moving.reshape(y_hat.shape[:-1] + (m, k)))

    def _sweep(self, x: np.ndarray, hat: np.ndarray) -> np.ndarray:
        """The sweep from (x, d^) with the state-dependent steps: the x half first (no dual step
        yet), then the dual steps from the new x."""
        n_g = self.problem.n_g
        y_hat, z_hat = hat[..., :n_g], hat[..., n_g:]
        hx = self.x_steps(x, y_hat)
        moved, _, equilibrium, g = sweep(self.problem, np.concatenate([x, hat], axis=-1), hx, 0.0, 0.0, self.wrench)
        hy, hz = self.dual_steps(moved[..., : self.n_x], hx, y_hat, g)
        y_new = y_hat + hy * (np.maximum(y_hat + g, 0.0) - y_hat)
        return np.concatenate([moved[..., : self.n_x], y_new, z_hat - hz * equilibrium], axis=-1)

    def step(self, u: np.ndarray) -> np.ndarray:
        n_x, n_g = self.n_x, self.problem.n_g
        dual = u[..., n_x:]
        beta = momentum(self.since_restart + 1)[..., None]
        hat = dual + beta * (dual - self.dual_prev)
        hat[..., :n_g] = np.maximum(hat[..., :n_g], 0.0)
        if self.constant is None:
            moved = self._sweep(u[..., :n_x], hat)
        else:
            hx, hy, hz = self.constant
            moved = sweep(self.problem, np.concatenate([u[..., :n_x], hat], axis=-1), hx, hy, hz, self.wrench)[0]
        dual_new = moved[..., n_x:]
        against = np.sum((dual_new - hat) * (dual_new - dual), axis=-1) < 0
        self.restarts += int(np.sum(against))
        self.since_restart = np.where(against, 0, self.since_restart + 1)
        self.dual_prev = dual.copy()  # a delay element holds a value, not a view of u
        return moved


def gershgorin_steps(problem: GraspProblem, J: np.ndarray, hx: np.ndarray, moving: np.ndarray):
    """(hy, hz) = 1 / the Gershgorin row sums of |A H A'|, A = [J; G], H = diag(hx), J the
    constraint gradients (..., m, k, 3), over the multiplier rows ``moving`` (..., m, k) and each
    row itself; hy capped at 1."""
    m, k = problem.m, problem.constraints.per_contact
    h = hx.reshape(hx.shape[:-1] + (m, 3))
    Gc = problem.G.reshape(6, m, 3)
    yy = np.abs(np.einsum("...ikc,...ic,...ilc->...ikl", J, h, J))  # within each contact
    yz = np.abs(np.einsum("...ikc,...ic,ric->...ikr", J, h, Gc))
    zz = np.abs(np.einsum("ric,...ic,sic->...rs", Gc, h, Gc))
    moving = moving.astype(float)
    own = np.diagonal(yy, axis1=-2, axis2=-1)
    y_sum = np.einsum("...ikl,...il->...ik", yy, moving) + (1 - moving) * own + yz.sum(-1)
    z_sum = np.einsum("...ikr,...ik->...r", yz, moving) + zz.sum(-1)
    # a row with (almost) no loop gain, a torque the contacts can hardly produce, gets the step
    # cap of the step rule, as a large step would only amplify rounding
    y_shape = y_sum.shape[:-2] + (m * k,)
    return np.minimum(1.0, 1.0 / y_sum.reshape(y_shape)), 1.0 / np.maximum(z_sum, 1 / MAX_DUAL_STEP)


def accelerated(made: Design, constant: bool = False) -> AcceleratedScheme:
    """The accelerated map of a design: x steps 1 / sum_j |Q~_ij| of its equivalent problem (the
    exact x update for a diagonal Q once the curvature is added); nothing else is set up. With
    ``constant`` the steps are set once, for the pyramid only: CONSTANT_X_FACTOR times those x
    steps and the dual steps of ``constant_steps`` for them."""
    exact = 1.0 / np.abs(made.problem.Q).sum(axis=1)
    if not constant:
        return AcceleratedScheme(exact)
    step_x = CONSTANT_X_FACTOR * exact
    return AcceleratedScheme(step_x, constant_steps(made.problem, step_x))


def constant_steps(problem: GraspProblem, step_x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The dual steps (hy, hz) of the constant-step momentum map: the Gershgorin steps over all
    the multiplier rows for the x steps ``step_x``, which hold for any set of moving rows. Only the
    pyramid has them: its gradients are constant and its curvature 0, so these steps keep
    D^1/2 A H A' D^1/2 <= 1 at every state, from the data alone. The paraboloid's
    x steps would need the envelope's curvature bound 2 y_max, and with it (and the gradients
    bounded by the envelope's tangential forces) the map did not settle in 10,000 steps on any of
    five designed benchmark grasps (docs/float_model.md, "Momentum on the dual integrators")."""
    if not isinstance(problem.friction, Pyramid):
        raise ProblemError(
            f"friction: constant-step momentum needs the pyramid (constant gradients, no curvature), not "
            f"{problem.friction.name!r}"
        )
    m, k = problem.m, problem.constraints.per_contact
    J = problem.constraints.grad(np.zeros((m, 3)))
    return gershgorin_steps(problem, J, step_x, np.ones((m, k), bool))
