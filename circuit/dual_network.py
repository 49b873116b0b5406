"""The dual network for the pyramid, the paraboloid and Coulomb's cone (docs/float_model.md, "The
dual network"): six integrators, the whitened grasp matrix as weights, and one projection
processor per contact.

    v   = G~' z                      weights: G~ = L^-1 G / sqrt(d), L L' = G G' / d   (Q = d I)
    x_i = P_i(v_i) / sqrt(d)         per contact: the nearest point of its friction set, the forces
    dz/dt = -lam (G~ sqrt(d) x + f~) f~ = L^-1 f_ext, through a fixed 6 x 6 weight

It solves the same problem as the paper's network, minimise 1/2 x'Qx s.t. G x = -f_ext and every
contact inside its friction set, for Q = d I and q = 0: x = P(G~'z) minimises the Lagrangian
1/2 |x|^2 - z'(G~ x + f~) over the friction sets, so z is the (whitened) equilibrium multiplier and
the network climbs the concave dual function D(z), whose gradient is -(G~ x + f~). Its equilibria
(G x = -f_ext with x = P(G~'z)) are exactly the KKT points, and every output x lies inside the
friction sets: at every instant it is the optimum for the load -G x, off only in balance.

The discrete map is gradient ascent on D with the step 1: the rows of G~ are orthonormal and P is
non-expansive (the nearest point of a convex set), so the gradient is 1-Lipschitz and step 1 is
1/L. D then increases at every step by at least half the squared gradient, and from every start the
map converges to a maximiser of D whenever one exists. With momentum (``momentum=True``) the duals
are extrapolated as in circuit.acceleration, z^ = z + beta_k (z - z_prev), with its gradient
restart: Nesterov's method on D, measured, not proved, with the restart.

The pyramid of contact i is {cos(a_j) x1 + sin(a_j) x2 <= c_i x3}, a_j = 2 pi j / K,
c_i = mu_i cos(pi/K). Its projection, in the order a fixed-point port computes it:

1. j = the facet of largest d_j = cos(a_j) v1 + sin(a_j) v2 (the first on a tie); if d_j <= c v3,
   v is inside: x = v.
2. the neighbour k = j + 1 if d_(j+1) >= d_(j-1), else j - 1 (the side v leans to); the projection
   onto facet j's plane p = v - (d_j - c v3) / (1 + c^2) (cos a_j, sin a_j, -c) stays on that side,
   and if it satisfies facet k, x = p (it then satisfies every facet).
3. else x is on the edge between facets j and k, r = (mu cos b, mu sin b, 1) with b = a_j +- pi/K:
   x = max(r.v, 0) / (1 + mu^2) r (the origin when v is in the polar cone).

Only constants multiply: 1 / (1 + c^2) and 1 / (1 + mu^2) per contact, the facets' and edges'
cosines and sines; no division in the loop.

The paraboloid |t|^2 <= mu n: outside it, x = (w / (1 + 2 l), s + mu l) for v = (w, s), with l > 0
the root of phi(l) = |w|^2 / (1 + 2 l)^2 - mu s - mu^2 l (x on the boundary). phi is decreasing and
convex, and phi(0) > 0, so Newton's method from l = 0 rises monotonically to the root without
overshooting (``project_paraboloid``).

The cone model is solved as Coulomb's exact cone |t| <= mu n, the set the reference solver uses
(the paper's network smooths its vertex only to have grad g there): its nearest point is v inside,
0 in the polar cone mu |w| <= -s, else (mu |w| + s) / (1 + mu^2) (mu w / |w|, 1) on the boundary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from circuit import limits
from circuit.acceleration import momentum as momentum_factor
from circuit.errors import InputTypeError
from circuit.friction import Paraboloid, Pyramid
from circuit.problem import GraspProblem, ProblemError

DEFAULT_TOL = 1e-10  # |G x + f_ext| / force_scale at which a run has settled
DEFAULT_MAX_STEPS = 100_000
DEFAULT_MAX_TIME = 2e4  # time constants 1/lam


def project_pyramid(v: np.ndarray, mu: np.ndarray, facets: int) -> np.ndarray:
    """The nearest point of each contact's pyramid (module docstring): v (..., m, 3) in the
    contacts' frames, mu (m,)."""
    v = np.asarray(v, dtype=float)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), v.shape[:-1])
    a = 2 * np.pi * np.arange(facets) / facets
    c = mu * np.cos(np.pi / facets)
    d = v[..., :1] * np.cos(a) + v[..., 1:2] * np.sin(a)  # (..., m, K)
    j = np.argmax(d, axis=-1)
    dj = np.take_along_axis(d, j[..., None], -1)[..., 0]
    excess = dj - c * v[..., 2]
    after = np.take_along_axis(d, ((j + 1) % facets)[..., None], -1)[..., 0]
    before = np.take_along_axis(d, ((j - 1) % facets)[..., None], -1)[..., 0]
    side = np.where(after >= before, 1, -1)
    normal = np.stack([np.cos(a[j]), np.sin(a[j]), -c], axis=-1)
    on_facet = v - (excess / (1 + c * c))[..., None] * normal
    k = (j + side) % facets
    p_k = on_facet[..., 0] * np.cos(a[k]) + on_facet[..., 1] * np.sin(a[k]) - c * on_facet[..., 2]
    b = a[j] + side * np.pi / facets
    edge = np.stack([mu * np.cos(b), mu * np.sin(b), np.ones_like(mu)], axis=-1)
    along = np.maximum(np.sum(edge * v, axis=-1), 0.0) / (1 + mu * mu)
    on_edge = along[..., None] * edge
    x = np.where((p_k <= 0)[..., None], on_facet, on_edge)
    return np.where((excess <= 0)[..., None], v, x)


# the paraboloid's root: Newton's steps from l = 0 until a step is below 1e-15 relative; measured at
# most 34 (median 11) over 200,000 points of |v| from 1e-6 to 1e6 and mu from 0.03 to 3
NEWTON_STEPS = 100


def project_paraboloid(v: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """The nearest point of each contact's paraboloid |t|^2 <= mu n (module docstring): v (..., m, 3)
    in the contacts' frames, mu (m,)."""
    v = np.asarray(v, dtype=float)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), v.shape[:-1])
    w, s = v[..., :2], v[..., 2]
    rho2 = np.sum(w * w, axis=-1)
    outside = rho2 > mu * s
    root = np.zeros_like(s)
    for _ in range(NEWTON_STEPS):
        grow = 1 + 2 * root
        value = rho2 / grow**2 - mu * s - mu * mu * root
        slope = -4 * rho2 / grow**3 - mu * mu
        step = np.where(outside, -value / slope, 0.0)
        root = root + step
        if np.all(step <= 1e-15 * (1 + root)):
            break
    t = w / (1 + 2 * root)[..., None]
    return np.where(outside[..., None], np.concatenate([t, (s + mu * root)[..., None]], axis=-1), v)


def project_cone(v: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """The nearest point of each contact's exact cone |t| <= mu n (module docstring): v (..., m, 3)
    in the contacts' frames, mu (m,)."""
    v = np.asarray(v, dtype=float)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), v.shape[:-1])
    w, s = v[..., :2], v[..., 2]
    rho = np.sqrt(np.sum(w * w, axis=-1))
    along = (mu * rho + s) / (1 + mu * mu)
    direction = w / np.where(rho > 0, rho, 1.0)[..., None]
    boundary = np.concatenate([(along * mu)[..., None] * direction, along[..., None]], axis=-1)
    x = np.where((mu * rho <= -s)[..., None], 0.0, boundary)
    return np.where((rho <= mu * s)[..., None], v, x)


# The paraboloid is not a cone: a tangential load T needs a normal force T^2 / mu, so the optimum,
# and the duals the map must climb to, grow like (force scale)^2 / mu while each step moves them by
# about the force scale. Beyond this ratio force_scale / mu (N over the coefficient, the paraboloid's
# own units) the map needs of the order of that many steps: on the paper's example at 1e6 N (ratio
# 1.7e6) it was still at residual 0.97 after 20,000 steps, and at 1e3 N (ratio 1.7e3) its map and
# circuit took more than 10 s. The benchmark's real grasps (at most 3 kg, mu >= 0.3) stay below 100.
PARABOLOID_DUAL_RATIO = 300.0


def paraboloid_ratio(problem: GraspProblem) -> float:
    """force_scale / min(mu) of a paraboloid problem (0 for the cone models): compare with
    PARABOLOID_DUAL_RATIO."""
    if not isinstance(problem.friction, Paraboloid):
        return 0.0
    return problem.force_scale / float(np.min(problem.mu))


def _objective_scale(problem: GraspProblem) -> float:
    """sqrt(d) for Q = d I and q = 0, the objectives the dual network solves; else a ProblemError."""
    d = float(problem.Q[0, 0])
    if not (np.array_equal(problem.Q, d * np.eye(3 * problem.m)) and d > 0):
        raise ProblemError("Q: the dual network needs Q = d I (a positive multiple of the identity)")
    if np.any(problem.q != 0):
        raise ProblemError("q: the dual network needs q = 0")
    return float(np.sqrt(d))


@dataclass(frozen=True)
class DualNetwork:
    """The weights of the dual network for one grasp (``dual_network``)."""

    problem: GraspProblem
    weight: np.ndarray  # G~ (6, 3m), orthonormal rows
    whiten: np.ndarray  # L^-1 (6, 6): the load input's weight
    scale: float  # sqrt(d)
    facets: int | None  # K of the pyramid, None for the paraboloid and the cone
    mu: np.ndarray  # the projections' mu (m,): the paraboloid's mu_i sqrt(d) in the forces sqrt(d) x

    def forces(self, z: np.ndarray) -> np.ndarray:
        """The projection processors' outputs x(z) (..., 3m) for duals z (..., 6)."""
        v = (np.asarray(z) @ self.weight).reshape(np.shape(z)[:-1] + (self.problem.m, 3))
        if self.facets is not None:
            x = project_pyramid(v, self.mu, self.facets)
        elif isinstance(self.problem.friction, Paraboloid):
            x = project_paraboloid(v, self.mu)
        else:
            x = project_cone(v, self.mu)
        return x.reshape(v.shape[:-2] + (-1,)) / self.scale

    def gradient(self, x: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """-(G~ sqrt(d) x + f~): the duals' input, the dual function's gradient at x = x(z)."""
        return -(self.scale * x @ self.weight.T + wrench @ self.whiten.T)

    def residual(self, x: np.ndarray, wrench: np.ndarray) -> float:
        """|G x + f_ext| / force_scale: the only error of x (it is inside the friction sets; the
        cone's exact one)."""
        return float(np.linalg.norm(self.problem.G @ x + wrench)) / self.problem.force_scale


def dual_network(problem: GraspProblem) -> DualNetwork:
    """The dual network's weights from the grasp's data alone (no solver); a ProblemError naming
    the field for an objective it does not solve (Q != d I, q != 0) or a G of rank below 6."""
    if not isinstance(problem, GraspProblem):
        raise InputTypeError(f"problem: expected a circuit.problem.GraspProblem, got {type(problem).__name__}")
    scale = _objective_scale(problem)
    G = problem.G / scale
    try:
        L = np.linalg.cholesky(G @ G.T)
    except np.linalg.LinAlgError:
        raise ProblemError("contacts: G has rank below 6, so some load direction has no contact force") from None
    if np.linalg.cond(L) > 1e8:
        raise ProblemError("contacts: G is nearly rank-deficient (condition number above 1e8)")
    whiten = np.linalg.solve(L, np.eye(6))
    if isinstance(problem.friction, Paraboloid):  # not a cone: the scaled forces see mu sqrt(d)
        return DualNetwork(problem, whiten @ G, whiten, scale, None, problem.mu * scale)
    facets = problem.friction.facets if isinstance(problem.friction, Pyramid) else None
    return DualNetwork(problem, whiten @ G, whiten, scale, facets, problem.mu)


@dataclass
class DualRun:
    """How a run of the dual network ended: ``status`` 'converged' or 'not_settled'; ``time`` in
    steps (the map) or seconds (continuous time)."""

    status: str
    message: str
    forces: np.ndarray
    z: np.ndarray
    time: float
    residual: float

    @property
    def success(self) -> bool:
        return self.status == "converged"


class DualMap:
    """The map's state: the duals z, the delay element z_prev and the steps since the last restart
    k (module docstring). ``step()`` advances once and returns the forces x of the step, computed
    from z^; ``z_hat`` is that z^."""

    def __init__(self, net: DualNetwork, wrench, z0, momentum: bool):
        self.net, self.wrench, self.momentum = net, wrench, momentum
        self.z = np.zeros(6) if z0 is None else limits.real_array(z0, (6,), "z0")
        self.z_prev, self.z_hat, self.k = self.z, self.z, 0

    def step(self) -> np.ndarray:
        beta = float(momentum_factor(np.asarray(self.k))) if self.momentum else 0.0
        self.z_hat = self.z + beta * (self.z - self.z_prev)
        x = self.net.forces(self.z_hat)
        z_new = self.z_hat + self.net.gradient(x, self.wrench)
        self.k = 0 if (z_new - self.z_hat) @ (z_new - self.z) < 0 else self.k + 1
        self.z_prev, self.z = self.z, z_new
        return x


def run_dual_map(
    net: DualNetwork,
    wrench=None,
    z0=None,
    momentum: bool = True,
    max_steps: int = DEFAULT_MAX_STEPS,
    tol: float = DEFAULT_TOL,
) -> DualRun:
    """Iterate the map (module docstring) from z0 (zero: every force zero) until the residual
    |G x + f_ext| / force_scale <= tol or ``max_steps`` have run."""
    wrench = net.problem.wrench if wrench is None else limits.real_array(wrench, (6,), "wrench")
    limits.positive_count(max_steps, "max_steps", limits.MAX_STEPS)
    limits.positive_real(tol, "tol")
    advance = DualMap(net, wrench, z0, momentum)
    for step in range(1, max_steps + 1):
        x = advance.step()
        res = net.residual(x, wrench)
        if res <= tol:
            return DualRun("converged", f"settled to residual {res:.2e} in {step} steps", x, advance.z_hat, step, res)
    return DualRun(
        "not_settled",
        f"no equilibrium after {max_steps} steps: residual {res:.2e} (the grasp may not resist this wrench)",
        x,
        advance.z_hat,
        max_steps,
        res,
    )


# The second-order circuit's damping per time constant (``settle_dual(momentum=True)``). The
# whitened gradient is 1-Lipschitz, so this is scale-free. With the restart the damping can be
# light: on 60 seeded grasps (paraboloid and pyramid:20, 5 per m = 3 to 30) 0.002, 0.005, 0.02 and
# 0.05 all settled every one within 630 to 1,270 time constants, but on a paraboloid grasp whose
# optimum is 13 times its load (docs/performance.md's m = 4 cell) 0.05 was still at a force error of
# 1e-3 after 20,000, 0.01 settled at 20,000, 0.005 within 10,230 and 0.002 within 5,110; damping 1
# is about the first-order circuit (29 to more than 20,000 on 20 of the grasps).
DAMPING = 0.002
RESTARTS_PER_CHUNK = 100_000  # a bound on the restart events one chunk may hold (never reached)


def settle_dual(
    net: DualNetwork,
    lam: float = 1.0,
    tol: float = DEFAULT_TOL,
    max_time: float = DEFAULT_MAX_TIME,
    progress=None,
    momentum: bool = False,
) -> DualRun:
    """The circuit in continuous time from z = 0 under the problem's wrench, in chunks of growing
    length until the residual is <= tol or ``max_time`` time constants have passed (``time`` in
    seconds, ``progress(seconds, residual)`` after every chunk).

    ``momentum=False``: six integrators dz/dt = lam grad D(z), a 1-Lipschitz right-hand side (an
    explicit Runge-Kutta method is stable at steps of a time constant). ``momentum=True``: each
    gets a velocity integrator in front, du/dt = lam (grad D(z) - DAMPING u), dz/dt = lam u, and a
    comparator on u . grad D discharges the six velocity capacitors when it turns negative (the
    continuous form of the map's restart): the energy 1/2 |u|^2 - D(z) then never rises."""
    limits.positive_real(lam, "lam")
    tol, max_time = limits.positive_real(tol, "tol"), limits.positive_real(max_time, "max_time")
    wrench = net.problem.wrench
    state, tau, chunk = np.zeros(12 if momentum else 6), 0.0, 10.0
    while True:
        state, failure = advance_circuit(net, wrench, state, (tau, tau + chunk), tol)
        tau += chunk
        z = state[:6]
        x = net.forces(z)
        res = net.residual(x, wrench)
        if progress is not None:
            progress(tau / lam, res)
        if failure or res <= tol or tau >= max_time:
            return _settled(failure, x, z, tau, lam, res, tol)
        chunk = min(2 * chunk, max_time - tau)


def _settled(failure: str, x, z, tau: float, lam: float, res: float, tol: float) -> DualRun:
    if failure:
        return DualRun("not_settled", failure, x, z, tau / lam, res)
    if res <= tol:
        return DualRun("converged", f"settled to residual {res:.2e} after {tau:g} time constants", x, z, tau / lam, res)
    message = f"no equilibrium reached after {tau:g} time constants: residual {res:.2e} (the grasp may not resist this wrench)"
    return DualRun("not_settled", message, x, z, tau / lam, res)


def advance_circuit(net: DualNetwork, wrench, state, span, tol: float) -> tuple[np.ndarray, str]:
    """The state at span[1] (tau), and "" or why the integrator failed."""
    tight = 1e-3 * tol * net.problem.force_scale  # the integrator's error stays below the criterion

    def gradient(z):
        return net.gradient(net.forces(z), wrench)

    if state.size == 6:
        solution = solve_ivp(lambda _t, z: gradient(z), span, state, method="DOP853", rtol=1e-12, atol=tight)
        return (solution.y[:, -1], "") if solution.success else (state, f"the integrator failed: {solution.message}")

    def rhs(_t, y):
        return np.concatenate([y[6:], gradient(y[:6]) - DAMPING * y[6:]])

    def downhill(_t, y):  # offset by the squared accuracy: at the optimum u . grad D is rounding noise
        return y[6:] @ gradient(y[:6]) + tight * tight

    downhill.terminal, downhill.direction = True, -1  # type: ignore[attr-defined]
    start = span[0]
    for _ in range(RESTARTS_PER_CHUNK):
        solution = solve_ivp(rhs, (start, span[1]), state, method="DOP853", rtol=1e-12, atol=tight, events=downhill)
        if not solution.success:
            return state, f"the integrator failed: {solution.message}"
        state = solution.y[:, -1].copy()
        if solution.status == 0:  # reached span[1]
            return state, ""
        state[6:] = 0.0  # the restart: the velocity capacitors discharged
        start = float(solution.t[-1])
    return state, f"more than {RESTARTS_PER_CHUNK} restarts in the chunk from {span[0]:g} time constants"
