"""Independent reference solvers for the grasping-force problem (docs/mathematics.md section 1).

Nothing here runs the network (only its KKT measure ``circuit.network.kkt_residuals`` is reused,
for the paraboloid and the pyramid). Four entry points:

- ``reference_solve``: Clarabel's conic interior-point method on the problem's model, then a
  Newton refinement on the KKT system of the identified active set, checked before it is kept;
- ``general_solve``: scipy's SLSQP on the same model, the "general-purpose solver" of the paper's
  Fig. 7 (it stands in for the Matlab optimisation toolbox);
- ``can_resist``: whether any admissible contact forces balance the wrench (a Clarabel feasibility
  problem);
- ``approximate_forces``: Clarabel's forces as they are, solved or almost (the envelope's bounds
  push them inside the friction model themselves).

Models, written here from docs/mathematics.md rather than taken from ``circuit.friction``, so that the tests
that compare the two catch a drift:

- ``paraboloid``: g_i = x_i1^2 + x_i2^2 - mu_i x_i3, the same g as the network;
- ``cone``: the EXACT Coulomb cone, g_i = |t_i| - mu_i x_i3 with t_i = (x_i1, x_i2). The network
  solves a smoothed cone strictly inside this one, so the network's answer is near, not equal to,
  this reference. g_i is not differentiable at t_i = 0; at a contact with zero force the
  multiplier y_i goes with a subgradient (s, -mu_i), |s| <= 1;
- ``cone`` with ``smoothed_cone``: the network's smoothed cone, g_i = sqrt(|t_i|^2 + eps^2) + eps
  - mu_i x_i3, differentiable everywhere; as a cone |(t_i, eps)| <= mu_i x_i3 - eps;
- ``pyramid:K``: g_ij = cos(a_j) x_i1 + sin(a_j) x_i2 - mu_i cos(pi/K) x_i3, a_j = 2 pi j / K,
  angles from the contact's first tangent t1, multipliers ordered contact by contact, facet j
  within a contact, as in ``circuit.friction``.

Sign conventions are the network's: g(x) <= 0 with y >= 0, and stationarity
Q x + q + grad_g(x) y - G' z = 0 with G x = -f_ext. Forces are in the problem's force unit, so y is
dimensionless for the paraboloid and a force for the cone and the pyramid, and z is a force
(its torque rows a force per length unit).
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp
from scipy.optimize import lsq_linear, minimize

from circuit.friction import Cone, Paraboloid, Pyramid
from circuit.network import KKTResiduals, join_state, kkt_residuals
from circuit.problem import GraspProblem

# A contact is taken to be at the vertex (zero force), or a constraint to be active, when it is
# within delta * force_scale of it in the IPM answer. The refinement tries these deltas, largest
# first, and keeps the candidate whose KKT residual is smallest: a wrong guess shows up as a
# negative multiplier, a violated constraint or a stationarity residual, so it loses.
ACTIVE_SET_DELTAS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
NEWTON_MAX_STEPS = 30
NEWTON_STEP_TOL = 1e-14  # Newton stops when a step is this small relative to the unknowns
ACCURATE_KKT = 1e-10  # a refined KKT residual above this is flagged in the message
# Clarabel stops at a duality gap of about 1e-8 (its defaults). The forces are then good only to
# about the square root of that (3e-5 and 7e-5 relative on degenerate pyramid:20 grasps of 16 and 30
# contacts, where dozens of facets sit within that error of being active), too coarse for the
# guesses above. When no guess refines to ACCURATE_KKT, Clarabel solves again with its gap and
# feasibility tolerances at TIGHT_TOLERANCE and the refinement starts from that answer.
TIGHT_TOLERANCE = 1e-12


class ReferenceSolverError(RuntimeError):
    """The reference solver could not give a trustworthy answer (the message says why)."""


# --- the friction models, written for the reference -------------------------------------------
class _ParaboloidModel:
    """g_i = |t_i|^2 - mu_i x_i3; as a cone: |(t_i, (mu_i x_i3 - 1)/2)| <= (mu_i x_i3 + 1)/2."""

    per_contact = 1
    smooth_at_vertex = True
    g_force_power = 2  # g is in force^2, so y (force / gradient of g) is dimensionless

    def __init__(self, mu: np.ndarray):
        self.mu = mu

    def g(self, x: np.ndarray) -> np.ndarray:
        return (x[:, 0] ** 2 + x[:, 1] ** 2 - self.mu * x[:, 2])[:, None]

    def grad(self, x: np.ndarray) -> np.ndarray:
        return np.stack([2 * x[:, 0], 2 * x[:, 1], -self.mu], axis=-1)[:, None, :]

    def curvature(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """sum_j y_ij Hessian(g_ij), per contact (m, 3, 3)."""
        h = np.zeros((len(self.mu), 3, 3))
        h[:, 0, 0] = h[:, 1, 1] = 2 * y[:, 0]
        return h

    def cone_rows(self, i: int, scale: float) -> tuple[np.ndarray, np.ndarray, object]:
        """Clarabel rows (A, b, cone) with s = b - A x_i in the cone, forces in units of scale."""
        half_mu = self.mu[i] / scale / 2
        A = np.array([[0, 0, -half_mu], [-1, 0, 0], [0, -1, 0], [0, 0, -half_mu]])
        return A, np.array([0.5, 0, 0, -0.5]), clarabel.SecondOrderConeT(4)

    def multipliers_from_dual(self, w: np.ndarray) -> np.ndarray:
        # A' w = -(w1, w2, mu/2 (w0 + w3)) must be y * grad g = y (2 t, -mu) at the optimum
        return np.array([(w[0] + w[3]) / 2])


class _CoulombModel:
    """g_i = |t_i| - mu_i x_i3, the exact cone; as a cone: |t_i| <= mu_i x_i3."""

    per_contact = 1
    smooth_at_vertex = False
    g_force_power = 1

    def __init__(self, mu: np.ndarray):
        self.mu = mu

    def g(self, x: np.ndarray) -> np.ndarray:
        return (np.hypot(x[:, 0], x[:, 1]) - self.mu * x[:, 2])[:, None]

    def grad(self, x: np.ndarray) -> np.ndarray:
        """The gradient where t_i != 0; at t_i = 0 the subgradient (0, 0, -mu_i)."""
        r = np.hypot(x[:, 0], x[:, 1])
        r = np.where(r > 0, r, 1.0)
        return np.stack([x[:, 0] / r, x[:, 1] / r, -self.mu], axis=-1)[:, None, :]

    def curvature(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        r = np.hypot(x[:, 0], x[:, 1])
        r = np.where(r > 0, r, 1.0)
        u = x[:, :2] / r[:, None]
        h = np.zeros((len(self.mu), 3, 3))
        h[:, :2, :2] = (np.eye(2) - u[:, :, None] * u[:, None, :]) * (y[:, 0] / r)[:, None, None]
        return h

    def cone_rows(self, i: int, scale: float) -> tuple[np.ndarray, np.ndarray, object]:
        A = np.array([[0, 0, -self.mu[i]], [-1, 0, 0], [0, -1, 0]])
        return A, np.zeros(3), clarabel.SecondOrderConeT(3)

    def multipliers_from_dual(self, w: np.ndarray) -> np.ndarray:
        # A' w = -(w1, w2, mu w0) must be y * (t/|t|, -mu)
        return np.array([w[0]])


class _SmoothedConeModel:
    """g_i = sqrt(|t_i|^2 + eps^2) + eps - mu_i x_i3, the network's smoothed cone, differentiable
    everywhere; as a cone: |(t_i, eps)| <= mu_i x_i3 - eps."""

    per_contact = 1
    smooth_at_vertex = True
    g_force_power = 1

    def __init__(self, mu: np.ndarray, eps: float):
        self.mu, self.eps = mu, eps

    def _radius(self, x: np.ndarray) -> np.ndarray:
        return np.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2 + self.eps**2)

    def g(self, x: np.ndarray) -> np.ndarray:
        return (self._radius(x) + self.eps - self.mu * x[:, 2])[:, None]

    def grad(self, x: np.ndarray) -> np.ndarray:
        r = self._radius(x)
        return np.stack([x[:, 0] / r, x[:, 1] / r, -self.mu], axis=-1)[:, None, :]

    def curvature(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        r = self._radius(x)
        t = x[:, :2]
        h = np.zeros((len(self.mu), 3, 3))
        h[:, :2, :2] = (np.eye(2) / r[:, None, None] - t[:, :, None] * t[:, None, :] / (r**3)[:, None, None]) * y[
            :, 0, None, None
        ]
        return h

    def cone_rows(self, i: int, scale: float) -> tuple[np.ndarray, np.ndarray, object]:
        # s = (mu x3 - eps, x1, x2, eps) in forces of unit scale
        A = np.array([[0, 0, -self.mu[i]], [-1, 0, 0], [0, -1, 0], [0, 0, 0]])
        e = self.eps / scale
        return A, np.array([-e, 0.0, 0.0, e]), clarabel.SecondOrderConeT(4)

    def multipliers_from_dual(self, w: np.ndarray) -> np.ndarray:
        # A' w = -(w1, w2, mu w0) must be y * (t / r, -mu)
        return np.array([w[0]])


class _PyramidModel:
    """g_ij = n_j . x_i with n_j = (cos a_j, sin a_j, -mu_i cos(pi/K)), a_j = 2 pi j / K."""

    smooth_at_vertex = True
    g_force_power = 1

    def __init__(self, mu: np.ndarray, facets: int):
        self.mu = mu
        self.per_contact = facets
        angles = 2 * np.pi * np.arange(facets) / facets
        self.normals = np.empty((len(mu), facets, 3))
        self.normals[:, :, 0] = np.cos(angles)
        self.normals[:, :, 1] = np.sin(angles)
        self.normals[:, :, 2] = -mu[:, None] * np.cos(np.pi / facets)

    def g(self, x: np.ndarray) -> np.ndarray:
        return np.einsum("mkc,mc->mk", self.normals, x)

    def grad(self, x: np.ndarray) -> np.ndarray:
        return self.normals

    def curvature(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.zeros((len(self.mu), 3, 3))

    def cone_rows(self, i: int, scale: float) -> tuple[np.ndarray, np.ndarray, object]:
        # s = -n_j . x_i >= 0
        return self.normals[i], np.zeros(self.per_contact), clarabel.NonnegativeConeT(self.per_contact)

    def multipliers_from_dual(self, w: np.ndarray) -> np.ndarray:
        return np.asarray(w)


def _model(
    problem: GraspProblem, smoothed_cone: bool = False
) -> _ParaboloidModel | _CoulombModel | _SmoothedConeModel | _PyramidModel:
    """The problem's model: for ``cone`` the exact cone, or with ``smoothed_cone`` the network's
    smoothed one (eps = smoothing * force scale)."""
    friction = problem.friction
    if isinstance(friction, Paraboloid):
        return _ParaboloidModel(problem.mu)
    if isinstance(friction, Cone):
        if smoothed_cone:
            return _SmoothedConeModel(problem.mu, friction.smoothing * problem.force_scale)
        return _CoulombModel(problem.mu)
    if isinstance(friction, Pyramid):
        return _PyramidModel(problem.mu, friction.facets)
    raise ReferenceSolverError(f"friction: no reference model for {friction!r}")


# --- results ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReferenceSolution:
    """The reference optimum, or the finding that the wrench cannot be resisted.

    status     'optimal' or 'infeasible' (then x, y, z, objective and kkt are None)
    x          (3m,) contact-frame forces
    y          (n_g,) friction multipliers, convention of the module docstring
    z          (6,) equilibrium multipliers
    objective  1/2 x'Qx + q'x
    kkt        KKT residuals (``circuit.network.KKTResiduals``; for the exact cone computed here,
               with the best subgradient at zero-force contacts and ``dual`` divided by the
               force scale since y is a force)
    refined    whether the Newton refinement was kept (False: the IPM answer, see message)
    """

    status: str
    model: str
    x: np.ndarray | None
    y: np.ndarray | None
    z: np.ndarray | None
    objective: float | None
    kkt: KKTResiduals | None
    refined: bool
    message: str

    @property
    def success(self) -> bool:
        return self.status == "optimal"

    @property
    def state(self) -> np.ndarray:
        """The network state u = (x, y, z) at this optimum: an equilibrium of the network for the
        paraboloid and the pyramid. For ``cone`` it is the exact cone's optimum, which the
        network's smoothed cone only approaches (within its smoothing error), so it is a close
        start or comparison point, not an exact equilibrium."""
        if self.status != "optimal":
            raise ValueError(f"state: the problem is {self.status}, there is no optimum")
        return join_state(self.x, self.y, self.z)


@dataclass(frozen=True)
class GeneralSolution:
    """The answer of the general-purpose solver (SLSQP); ``success`` is SLSQP's own verdict."""

    x: np.ndarray
    objective: float
    success: bool
    iterations: int
    message: str


# --- Clarabel -------------------------------------------------------------------------------
def _conic_data(problem: GraspProblem, model, scale):
    """Constraint rows for Clarabel in scaled forces x / scale: equilibrium, then the contacts."""
    n = 3 * problem.m
    blocks, rhs, cones = [problem.G], [-problem.wrench / scale], [clarabel.ZeroConeT(6)]
    for i in range(problem.m):
        rows, b, cone = model.cone_rows(i, scale)
        block = np.zeros((rows.shape[0], n))
        block[:, 3 * i : 3 * i + 3] = rows
        blocks.append(block)
        rhs.append(b)
        cones.append(cone)
    return sp.csc_matrix(np.vstack(blocks)), np.concatenate(rhs), cones


def _clarabel(problem, model, scale, with_objective, tolerance=None):
    """Clarabel's solution; tolerance, if given, replaces its gap and feasibility tolerances."""
    A, b, cones = _conic_data(problem, model, scale)
    n = 3 * problem.m
    if with_objective:
        P, c = sp.csc_matrix(np.triu(problem.Q)), problem.q / scale
    else:
        P, c = sp.csc_matrix((n, n)), np.zeros(n)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    if tolerance is not None:
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = tolerance
    return clarabel.DefaultSolver(P, c, A, b, cones, settings).solve()


def _infeasible_or_raise(status, what):
    """True for primal infeasibility, False for a solved problem; anything else raises."""
    if status == clarabel.SolverStatus.Solved:
        return False
    if status == clarabel.SolverStatus.PrimalInfeasible:
        return True
    raise ReferenceSolverError(f"{what}: Clarabel stopped with status {status}; no reference answer")


def approximate_forces(problem: GraspProblem) -> np.ndarray | None:
    """Clarabel's forces (3m,) for the network's model (the smoothed cone for ``cone``), solved or
    almost solved: they meet the constraints to its tolerance only. None when it ends otherwise."""
    scale = problem.force_scale
    solution = _clarabel(problem, _model(problem, smoothed_cone=True), scale, with_objective=True)
    if solution.status not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
        return None
    return scale * np.asarray(solution.x)


def can_resist(problem: GraspProblem) -> bool:
    """Whether some forces inside the problem's friction model (the exact cone for ``cone``)
    balance the wrench: Clarabel on the feasibility problem. Raises ReferenceSolverError if
    Clarabel reaches neither verdict."""
    model = _model(problem)
    solution = _clarabel(problem, model, problem.force_scale, with_objective=False)
    return not _infeasible_or_raise(solution.status, "feasibility")


# --- KKT residuals --------------------------------------------------------------------------
def _coulomb_kkt(problem, x, y, z):
    """KKT residuals of the exact cone, same scaling as ``kkt_residuals``; y is divided by the
    force scale in ``dual`` because it is a force here. At a contact with t_i = 0 the
    stationarity residual uses the subgradient (s, -mu_i), |s| <= 1, that fits best."""
    m, f = problem.m, problem.force_scale
    xc = x.reshape(m, 3)
    r = (problem.Q @ x + problem.q - problem.G.T @ z).reshape(m, 3)
    tangential = np.hypot(xc[:, 0], xc[:, 1])
    g = tangential - problem.mu * xc[:, 2]
    residual = np.empty((m, 3))
    residual[:, 2] = r[:, 2] - problem.mu * y
    smooth = tangential > 0
    unit = xc[:, :2] / np.where(smooth, tangential, 1.0)[:, None]
    residual[:, :2] = r[:, :2] + y[:, None] * unit
    # t_i = 0: the tangential part r_t + y s can vanish for |s| <= 1 when |r_t| <= y
    excess = np.maximum(np.hypot(r[:, 0], r[:, 1]) - np.maximum(y, 0.0), 0.0)
    residual[~smooth, :2] = 0.0
    residual[~smooth, 0] = excess[~smooth]
    return KKTResiduals(
        stationarity=float(np.linalg.norm(residual)) / f,
        equilibrium=float(np.linalg.norm(problem.G @ x + problem.wrench)) / f,
        friction=float(np.max(g, initial=0.0)) / f,
        dual=float(np.max(-y, initial=0.0)) / f,
        complementarity=float(np.max(np.abs(y * g), initial=0.0)) / f,
    )


def _kkt(problem, model, x, y, z):
    if isinstance(model, _CoulombModel):
        return _coulomb_kkt(problem, x, y, z)
    return kkt_residuals(problem, join_state(x, y, z))


# --- refinement -------------------------------------------------------------------------------
def _active_set(problem, model, x, delta):
    """(vertex contacts, active constraints as an (m, k) mask) for threshold delta."""
    scale = problem.force_scale
    xc = x.reshape(problem.m, 3)
    vertex = np.linalg.norm(xc, axis=1) <= delta * scale
    g, grad = model.g(xc), model.grad(xc)
    distance = -g / np.linalg.norm(grad, axis=-1)  # to the constraint surface, to first order
    # at a vertex |g| <= |grad g| |x_i| (to first order), so every constraint there is active;
    # the exact cone's vertex gets a free multiplier vector instead (see _newton)
    active = distance <= delta * scale
    if not model.smooth_at_vertex:
        active &= ~vertex[:, None]
    return vertex, active


def _newton(problem, model, x, y, z, vertex, active):
    """Newton (Gauss-Newton with least-squares steps) on the KKT equations of one active set:

        Q x + q + sum_active y_j grad g_j(x) - G' z - [vertex, cone] r_i = 0
        G x + f_ext = 0,   g_j(x) = 0 (active, not at a vertex),   x_i = 0 (vertex contacts)

    r_i is the free multiplier vector of a zero-force contact of the exact cone, whose g has no
    gradient there. The system may be over- or under-determined (a degenerate vertex has more
    active equations than unknowns, a pyramid vertex more multipliers); least-squares steps are
    the smallest corrections, so non-unique multipliers stay near the IPM's.
    Returns (x, y, z) with y as an (m, k) array, zero off the active set; at a zero-force
    contact of the exact cone y_i = r_i3 / mu_i goes with the subgradient -r_it / y_i."""
    m, k, n = problem.m, model.per_contact, 3 * problem.m
    free_vertex = np.flatnonzero(vertex) if not model.smooth_at_vertex else np.array([], dtype=int)
    active_idx = np.argwhere(active)  # rows (contact, facet)
    equation_idx = np.argwhere(active & ~vertex[:, None])
    vertex_idx = np.flatnonzero(vertex)
    n_y, n_r = len(active_idx), 3 * len(free_vertex)
    x = x.copy()
    x.reshape(m, 3)[vertex] = 0.0
    ya = y.reshape(m, k)[active].copy()
    stationarity0 = problem.Q @ x + problem.q - problem.G.T @ z
    r = np.concatenate([stationarity0[3 * i : 3 * i + 3] for i in free_vertex]) if n_r else np.zeros(0)
    z = z.copy()
    for _ in range(NEWTON_MAX_STEPS):
        xc = x.reshape(m, 3)
        yfull = np.zeros((m, k))
        yfull[active] = ya
        grad = model.grad(xc)
        g = model.g(xc)
        # equations
        stationarity = problem.Q @ x + problem.q + np.einsum("mkc,mk->mc", grad, yfull).ravel() - problem.G.T @ z
        for j, i in enumerate(free_vertex):
            stationarity[3 * i : 3 * i + 3] -= r[3 * j : 3 * j + 3]
        residual = np.concatenate(
            [
                stationarity,
                problem.G @ x + problem.wrench,
                g[tuple(equation_idx.T)] if len(equation_idx) else np.zeros(0),
                xc[vertex_idx].ravel(),
            ]
        )
        # Jacobian, unknowns (x, y_active, z, r)
        J = np.zeros((len(residual), n + n_y + 6 + n_r))
        curvature = model.curvature(xc, yfull)
        for i in range(m):
            J[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = curvature[i]
        J[:n, :n] += problem.Q
        for col, (i, j) in enumerate(active_idx):
            J[3 * i : 3 * i + 3, n + col] = grad[i, j]
        J[:n, n + n_y : n + n_y + 6] = -problem.G.T
        for j, i in enumerate(free_vertex):
            J[3 * i : 3 * i + 3, n + n_y + 6 + 3 * j : n + n_y + 9 + 3 * j] = -np.eye(3)
        J[n : n + 6, :n] = problem.G
        row = n + 6
        for i, j in equation_idx:
            J[row, 3 * i : 3 * i + 3] = grad[i, j]
            row += 1
        for i in vertex_idx:
            J[row : row + 3, 3 * i : 3 * i + 3] = np.eye(3)
            row += 3
        step = np.linalg.lstsq(J, -residual, rcond=None)[0]
        x = x + step[:n]
        ya = ya + step[n : n + n_y]
        z = z + step[n + n_y : n + n_y + 6]
        r = r + step[n + n_y + 6 :]
        if np.linalg.norm(step) <= NEWTON_STEP_TOL * np.linalg.norm(np.concatenate([x, ya, z, r])):
            break
    x.reshape(m, 3)[vertex] = 0.0
    yfull = np.zeros((m, k))
    yfull[active] = ya
    for j, i in enumerate(free_vertex):
        yfull[i, 0] = r[3 * j + 2] / problem.mu[i]
    return x, yfull, z


def _recover_multipliers(problem, model, x, active):
    """Multipliers y_active >= 0 and z that fit stationarity best at fixed x (bounded least
    squares; used when the Newton multipliers of a degenerate point came out negative)."""
    m, k, n = problem.m, model.per_contact, 3 * problem.m
    grad = model.grad(x.reshape(m, 3))
    active_idx = np.argwhere(active)
    J = np.zeros((n, len(active_idx) + 6))
    for col, (i, j) in enumerate(active_idx):
        J[3 * i : 3 * i + 3, col] = grad[i, j]
    J[:, len(active_idx) :] = -problem.G.T
    lower = np.concatenate([np.zeros(len(active_idx)), np.full(6, -np.inf)])
    fit = lsq_linear(J, -(problem.Q @ x + problem.q), bounds=(lower, np.inf), method="bvls")
    y = np.zeros((m, k))
    y[active] = fit.x[: len(active_idx)]
    return y, fit.x[len(active_idx) :]


def _refine(problem, model, x, y, z):
    """Try each active-set guess; return (kkt, x, y, z) of the best refined point."""
    best, seen = None, set()
    for delta in ACTIVE_SET_DELTAS:
        vertex, active = _active_set(problem, model, x, delta)
        key = (vertex.tobytes(), active.tobytes())
        if key in seen:
            continue
        seen.add(key)
        try:
            xr, yr, zr = _newton(problem, model, x, y, z, vertex, active)
        except np.linalg.LinAlgError:  # a diverging guess; the others are still tried
            continue
        if not np.all(np.isfinite(np.concatenate([xr, yr.ravel(), zr]))):
            continue
        # (the exact cone's vertex multiplier is a vector in a second-order cone, not a bound)
        if model.smooth_at_vertex and np.any(yr < 0):
            yr, zr = _recover_multipliers(problem, model, xr, active)
        kkt = _kkt(problem, model, xr, yr.ravel(), zr)
        if best is None or kkt.worst < best[0].worst:
            best = (kkt, xr, yr.ravel(), zr)
    return best


def _interior_point(problem, model, solution):
    """(x, y, z, kkt) of Clarabel's answer, in the module's units and signs."""
    scale = problem.force_scale
    x = scale * np.asarray(solution.x)
    dual = np.asarray(solution.z)
    z = -scale * dual[:6]
    per_contact, row = [], 6
    for i in range(problem.m):
        size = model.cone_rows(i, scale)[0].shape[0]
        per_contact.append(model.multipliers_from_dual(dual[row : row + size]))
        row += size
    y = scale ** (2 - model.g_force_power) * np.concatenate(per_contact)
    return x, y, z, _kkt(problem, model, x, y, z)


def _better(a, b):
    """The one of two (kkt, x, y, z) points (either may be None) with the smaller KKT residual."""
    if a is None or (b is not None and b[0].worst < a[0].worst):
        return b
    return a


def _refine_tightly(problem, model, ipm, candidate):
    """The tight re-solve (TIGHT_TOLERANCE) when the refinement of the first answer fell short:
    (IPM point, refined candidate, message part), each the better of the two solves'. Clarabel's
    'almost solved' is accepted here as a start for the refinement, not as an IPM answer."""
    solution = _clarabel(problem, model, problem.force_scale, True, TIGHT_TOLERANCE)
    message = f"; Clarabel re-solved at tolerance {TIGHT_TOLERANCE:.0e}: {solution.status}"
    message += f" in {solution.iterations} iterations"
    if solution.status not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
        return ipm, candidate, message
    x, y, z, kkt = _interior_point(problem, model, solution)
    if solution.status == clarabel.SolverStatus.Solved:
        ipm = _better(ipm, (kkt, x, y, z))
    return ipm, _better(candidate, _refine(problem, model, x, y, z)), message


def reference_solve(problem: GraspProblem, refine: bool = True, smoothed_cone: bool = False) -> ReferenceSolution:
    """The optimum of the problem's model by Clarabel, refined (see module docstring); with
    ``smoothed_cone`` a cone problem's optimum on the network's smoothed cone instead of the exact
    one (the hardware design widens the smoothing into a margin, ``circuit.hardware.components``).

    Raises ReferenceSolverError when Clarabel ends in anything but 'solved' or 'primal
    infeasible' (an 'almost solved' answer is not a reference). When no refinement of Clarabel's
    answer reaches ACCURATE_KKT, Clarabel solves again at TIGHT_TOLERANCE and the refinement is
    tried from there. A refinement is kept only if its KKT residual is smaller than the IPM's;
    ``refined`` and ``message`` say which was kept."""
    model = _model(problem, smoothed_cone)
    solution = _clarabel(problem, model, problem.force_scale, with_objective=True)
    if _infeasible_or_raise(solution.status, "optimisation"):
        return ReferenceSolution(
            "infeasible",
            problem.friction.name,
            None,
            None,
            None,
            None,
            None,
            False,
            "Clarabel: primal infeasible, no admissible contact forces balance the wrench",
        )
    x, y, z, kkt = _interior_point(problem, model, solution)
    message = f"Clarabel solved in {solution.iterations} iterations, KKT residual {kkt.worst:.2e}"
    refined = False
    if refine:
        ipm, candidate = (kkt, x, y, z), _refine(problem, model, x, y, z)
        if candidate is None or candidate[0].worst > ACCURATE_KKT:
            ipm, candidate, retry = _refine_tightly(problem, model, ipm, candidate)
            message += retry
        if candidate is not None and candidate[0].worst < ipm[0].worst:
            kkt, x, y, z = candidate
            refined = True
            message += f"; refined to {kkt.worst:.2e}"
            if kkt.worst > ACCURATE_KKT:
                message += " (short of full accuracy: an ill-conditioned, nearly unresistible grasp?)"
        else:
            kkt, x, y, z = ipm
            message += f"; no refinement improved on it, the IPM answer is kept (KKT residual {kkt.worst:.2e}"
            message += ": its forces may be off by about the square root of that)"
    objective = float(0.5 * x @ problem.Q @ x + problem.q @ x)
    return ReferenceSolution("optimal", problem.friction.name, x, y, z, objective, kkt, refined, message)


# --- the general-purpose solver -------------------------------------------------------------
def general_solve(problem: GraspProblem, x0=None, max_iterations: int = 500) -> GeneralSolution:
    """SLSQP on the problem's model, in forces scaled by the force scale.

    Constraints: G x = -f_ext and -g(x) >= 0 with the g of the module docstring. For the exact
    cone, g is not differentiable at t_i = 0 and SLSQP is given the subgradient (0, 0, -mu_i)
    there, so SLSQP may stop near an unloaded contact without certifying the answer (success
    False). The smooth squared form mu_i^2 x_i3^2 - |t_i|^2 >= 0, x_i3 >= 0 does worse: its
    gradient vanishes at the vertex and SLSQP often fails on it or stops at a wrong point.
    The default start x0 is the least-norm solution of G x = -f_ext."""
    scale = problem.force_scale
    model = _model(problem)
    m = problem.m
    G, f = problem.G, problem.wrench / scale
    if x0 is None:
        start = np.linalg.lstsq(G, -f, rcond=None)[0]
    else:
        start = np.asarray(x0, dtype=float) / scale
        if start.shape != (3 * m,):
            raise ValueError(f"x0: expected {3 * m} finite numbers, got shape {start.shape}")
        if not np.all(np.isfinite(start)):
            raise ValueError("x0: contains NaN or infinite values")
    Q, q = problem.Q, problem.q / scale
    g_unit = scale**model.g_force_power

    def friction(xs):
        return -model.g(scale * xs.reshape(m, 3)).ravel() / g_unit

    def friction_jacobian(xs):
        grad = -model.grad(scale * xs.reshape(m, 3)) * scale / g_unit
        J = np.zeros((m * model.per_contact, 3 * m))
        for i in range(m):
            J[i * model.per_contact : (i + 1) * model.per_contact, 3 * i : 3 * i + 3] = grad[i]
        return J

    result = minimize(
        lambda xs: 0.5 * xs @ Q @ xs + q @ xs,
        start,
        jac=lambda xs: Q @ xs + q,
        method="SLSQP",
        constraints=[
            {"type": "eq", "fun": lambda xs: G @ xs + f, "jac": lambda xs: G},
            {"type": "ineq", "fun": friction, "jac": friction_jacobian},
        ],
        options={"maxiter": max_iterations, "ftol": 1e-14},
    )
    x = scale * result.x
    return GeneralSolution(
        x=x,
        objective=float(0.5 * x @ problem.Q @ x + problem.q @ x),
        success=bool(result.success),
        iterations=int(result.nit),
        message=str(result.message),
    )
