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


def _parts(problem: GraspProblem, u, wrench):
    """The three residual groups F(u) of Theorem 2 and the constraint values."""
    x, y, z = split_state(problem, u)
    cons = problem.constraints
    xc = x.reshape(x.shape[:-1] + (problem.m, 3))
    g = cons.g(xc).reshape(x.shape[:-1] + (problem.n_g,))
    k = cons.per_contact
    grad = cons.grad(xc)  # (..., m, k, 3)
    grad_y = np.einsum("...mkc,...mk->...mc", grad, y.reshape(y.shape[:-1] + (problem.m, k)))
    stationarity = x @ problem.Q.T + problem.q + grad_y.reshape(x.shape) - z @ problem.G
    equilibrium = x @ problem.G.T + wrench
    projection = np.maximum(y + g, 0.0) - y
    return stationarity, projection, equilibrium, g


def network_rhs(problem: GraspProblem, u, wrench=None, lam: float = 1.0):
    """du/dt of equation (4); ``wrench`` defaults to the problem's f_ext."""
    wrench = problem.wrench if wrench is None else wrench
    stationarity, projection, equilibrium, _ = _parts(problem, u, wrench)
    return lam * join_state(-stationarity, projection, -equilibrium)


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
