"""The network of the paper's equation (4), written directly from the formula, with its energy.

State u = (x, y, z): x (3m) contact forces, y (n_g) friction multipliers, z (6) equilibrium
multipliers, flat in that order. Vectorised over leading batch axes of u.

    dx/dt = lam * ( -Q x - q - grad_g(x) y + G' z )
    dy/dt = lam * ( max(y + g(x), 0) - y )
    dz/dt = lam * ( -G x - f_ext )

This module is the mathematical statement; ``circuit.blocks`` builds the same thing as the
Fig. 1 circuit and is tested against it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from circuit.friction import dense_gradient
from circuit.problem import GraspProblem


def split_state(problem: GraspProblem, u):
    """Views (x, y, z) of a state (..., 3m + n_g + 6)."""
    n_x, n_g = 3 * problem.m, problem.n_g
    return u[..., :n_x], u[..., n_x : n_x + n_g], u[..., n_x + n_g :]


def join_state(x, y, z):
    return np.concatenate([x, y, z], axis=-1)


def initial_state(problem: GraspProblem, x0=None):
    """Zero multipliers (y >= 0 as the theorems need) and x0 (default zero)."""
    u = np.zeros(problem.state_size)
    if x0 is not None:
        u[: 3 * problem.m] = x0
    return u


def constraint_values(constraints, x):
    """g(x) for forces x (..., 3m) and a bound friction model: (..., n_g), what the g processors
    compute."""
    g = constraints.g(x.reshape(x.shape[:-1] + (-1, 3)))  # (..., m, k)
    return g.reshape(g.shape[:-2] + (-1,))


def multiplier_pull(constraints, x, y):
    """grad_g(x) y for forces x (..., 3m) and multipliers y (..., n_g): (..., 3m), what the grad_g
    processors compute."""
    grad = constraints.grad(x.reshape(x.shape[:-1] + (-1, 3)))  # (..., m, k, 3)
    grad_y = np.einsum("...mkc,...mk->...mc", grad, y.reshape(y.shape[:-1] + (-1, constraints.per_contact)))
    return grad_y.reshape(x.shape)


def _stationarity(problem: GraspProblem, x, y, z):
    """The x residual group of Theorem 2: Q x + q + grad_g(x) y - G' z."""
    return x @ problem.Q.T + problem.q + multiplier_pull(problem.constraints, x, y) - z @ problem.G


def _dual_parts(problem: GraspProblem, x, y, wrench):
    """The y and z residual groups of Theorem 2 (projection, equilibrium) and the constraint values."""
    g = constraint_values(problem.constraints, x)
    return np.maximum(y + g, 0.0) - y, x @ problem.G.T + wrench, g


def _parts(problem: GraspProblem, u, wrench):
    """The three residual groups F(u) of Theorem 2 and the constraint values."""
    x, y, z = split_state(problem, u)
    projection, equilibrium, g = _dual_parts(problem, x, y, wrench)
    return _stationarity(problem, x, y, z), projection, equilibrium, g


def sweep(problem: GraspProblem, u, step_x, step_y, step_z, wrench):
    """One x-first sweep of the discrete map with the given steps (broadcast against u's rows):
    x from the old state, then y and z from the new x. Returns the new state and the signals on
    the way (stationarity, equilibrium, g)."""
    x, y, z = split_state(problem, u)
    stationarity = _stationarity(problem, x, y, z)
    x_new = x - step_x * stationarity
    projection, equilibrium, g = _dual_parts(problem, x_new, y, wrench)
    return join_state(x_new, y + step_y * projection, z - step_z * equilibrium), stationarity, equilibrium, g


def network_rhs(problem: GraspProblem, u, wrench=None, lam: float = 1.0):
    """du/dt of equation (4); ``wrench`` defaults to the problem's f_ext."""
    wrench = problem.wrench if wrench is None else wrench
    stationarity, projection, equilibrium, _ = _parts(problem, u, wrench)
    return lam * join_state(-stationarity, projection, -equilibrium)


def network_jacobian(problem: GraspProblem, u):
    """d(du/dt)/du of equation (4) at one state u, lam = 1 (dense, (N, N)): what the implicit
    integrators would otherwise estimate with N right-hand-side calls, at every kink of max(., 0)
    again. Where y_j + g_j(x) > 0 the y row follows g_j (d/dx = its gradient row, d/dy = 0); where
    the limiter is off it is -y_j's own decay. The wrench does not enter (it is a constant input)."""
    x, y, _ = split_state(problem, u)
    m, k, n_x = problem.m, problem.friction.per_contact, 3 * problem.m
    cons = problem.constraints
    contacts = x.reshape(m, 3)
    J = dense_gradient(cons.grad(contacts)).T  # (n_g, 3m)
    curvature = cons.hessian_weighted(contacts, y.reshape(m, k))  # (m, 3, 3)
    on = (y + constraint_values(cons, x)) > 0
    n_g = problem.n_g
    jac = np.zeros((problem.state_size,) * 2)
    jac[:n_x, :n_x] = -problem.Q
    for i in range(m):
        jac[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] -= curvature[i]
    jac[:n_x, n_x : n_x + n_g] = -J.T
    jac[:n_x, n_x + n_g :] = problem.G.T
    jac[n_x : n_x + n_g, :n_x] = np.where(on[:, None], J, 0.0)
    jac[n_x : n_x + n_g, n_x : n_x + n_g] = np.diag(np.where(on, 0.0, -1.0))
    jac[n_x + n_g :, :n_x] = -problem.G
    return jac


def energy(problem: GraspProblem, u, wrench=None):
    """The paper's convergence energy V(u) (Figs. 5 and 6): zero exactly at an equilibrium."""
    wrench = problem.wrench if wrench is None else wrench
    s, p, e, _ = _parts(problem, u, wrench)
    return 0.5 * (np.sum(s**2, -1) + np.sum(p**2, -1) + np.sum(e**2, -1))


def lyapunov(problem: GraspProblem, u, u_star, wrench=None):
    """Theorem 2's E(u) = E0(u) + |u - u*|^2 / 2, non-increasing along every trajectory, where

    E0(u) = |Qx + q + grad_g y - G'z|^2 / 2 + |Gx + f_ext|^2 / 2
            + g(x)' [(y + g(x))+ - y] - |(y + g(x))+ - y|^2 / 2.
    """
    wrench = problem.wrench if wrench is None else wrench
    s, p, e, g = _parts(problem, u, wrench)
    e0 = 0.5 * np.sum(s**2, -1) + 0.5 * np.sum(e**2, -1) + np.sum(g * p, -1) - 0.5 * np.sum(p**2, -1)
    return e0 + 0.5 * np.sum((u - u_star) ** 2, -1)


@dataclass(frozen=True)
class KKTResiduals:
    """Residuals of the optimality conditions, each divided by the problem's force scale.

    stationarity     |Qx + q + grad_g(x) y - G'z|
    equilibrium      |G x + f_ext|
    friction         max_i max(g_i(x), 0)   (largest constraint violation)
    dual             max_i max(-y_i, 0)
    complementarity  max_i |y_i g_i(x)|
    """

    stationarity: float
    equilibrium: float
    friction: float
    dual: float
    complementarity: float

    @property
    def worst(self) -> float:
        return max(self.stationarity, self.equilibrium, self.friction, self.dual, self.complementarity)


def kkt_residuals(problem: GraspProblem, u, wrench=None) -> KKTResiduals:
    wrench = problem.wrench if wrench is None else wrench
    s, _, e, g = _parts(problem, u, wrench)
    _, y, _ = split_state(problem, u)
    f = problem.force_scale
    return KKTResiduals(
        stationarity=float(np.linalg.norm(s)) / f,
        equilibrium=float(np.linalg.norm(e)) / f,
        friction=float(np.max(g, initial=0.0)) / f,
        dual=float(np.max(-y, initial=0.0)),
        complementarity=float(np.max(np.abs(y * g), initial=0.0)) / f,
    )


def natural_residual(problem: GraspProblem, u, wrench=None):
    """|F(u)| / force_scale: the network's speed at u for lam = 1, zero only at equilibria."""
    return np.sqrt(2 * energy(problem, u, wrench)) / problem.force_scale
