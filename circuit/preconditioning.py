"""The improved network: an equivalent problem folded into Fig. 1's weights, and its steps, from the
problem's data and its load envelope alone (docs/float_model.md, "The improved network").

Three changes of variables and constraints, none of which adds a block to the circuit:

- per-contact force units: x_i = s_i x~_i. The objective becomes 1/2 x~'(S Q S / c) x~ + (S q / c)'x~
  (c > 0 an objective unit), G's columns are scaled by s_i, and g_i(S x~) is divided by s_i^p
  (p = 2 for the paraboloid, whose mu_i becomes mu_i / s_i; p = 1 for the cone and the pyramid,
  whose mu_i stays): a change of the weights Q, q, G' and G and of the g processors' mu;
- whitening of the equilibrium constraint: L^-1 G S x~ = -L^-1 f_ext with L L' = G S Q~^-1 S G'
  (a 6 x 6 Cholesky factor): a change of the weights G' and G and of the f_ext input, which the
  circuit receives through L^-1;
- per-integrator steps (time constants) computed from the same data by ``step_rule``.

The equivalent problem has the same friction model form, so every function of ``circuit.network``
runs it; its KKT points are those of the original problem mapped by ``Preconditioner.state``, and
the physical forces come back exactly as x = S x~ (``Preconditioner.forces``).

The step rule (docs/float_model.md): hx_i = 1 / (sum_j |Q~_ij| + kappa_i) with kappa_i a bound on the
friction term's curvature (2 y~ for the paraboloid's tangential rows, 0 else), so that the x update
is a contraction for fixed multipliers and, for a diagonal Q and a linear g (the pyramid), is the
exact minimiser of the Lagrangian: the map is then projected gradient ascent on the dual function,
whose Hessian A~ H A~' (A~ = [J~; G~], H = diag(hx)) the force units and the whitening make
<= 1 per block, so that a dual step omega < 1 keeps the whole Hessian times the steps below 2, the
condition for an increasing dual function from every start.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from circuit.envelope import LoadEnvelope
from circuit.friction import Cone, Paraboloid, Pyramid
from circuit.network import join_state, split_state
from circuit.problem import Contact, GraspProblem, ProblemError


@dataclass(frozen=True, init=False)
class EquivalentProblem(GraspProblem):
    """A GraspProblem whose grasp matrix is given (the whitened, column-scaled G~) instead of built
    from the contacts' positions; everything else as GraspProblem."""

    grasp_matrix: np.ndarray | None

    def __init__(
        self,
        contacts: Iterable[Contact],
        wrench: ArrayLike,
        friction: Paraboloid | Cone | Pyramid | str = "paraboloid",
        Q: ArrayLike | None = None,
        q: ArrayLike | None = None,
        envelope: LoadEnvelope | None = None,
        grasp_matrix: np.ndarray | None = None,
    ) -> None:
        super().__init__(contacts, wrench, friction, Q, q, envelope)
        object.__setattr__(self, "grasp_matrix", grasp_matrix)
        G = np.asarray(self.grasp_matrix, dtype=float)
        if G.shape != (6, 3 * self.m):
            raise ProblemError(f"grasp_matrix: expected shape (6, {3 * self.m}), got {G.shape}")
        object.__setattr__(self, "_G", G)

    def with_wrench(self, wrench) -> EquivalentProblem:
        return EquivalentProblem(
            self.contacts, wrench, self.friction, self.Q, self.q, self.envelope, grasp_matrix=self.grasp_matrix
        )


def _power(friction) -> int:
    """p such that g(s x) = s^p g(x) for the model's dominant term (the paraboloid's |t|^2: 2)."""
    return 2 if isinstance(friction, Paraboloid) else 1


@dataclass(frozen=True)
class Preconditioner:
    """The change of variables: per-contact force units ``contact_scale`` (m,), the whitening factor
    ``whitening`` L (6 x 6, lower triangular; the identity for the paper's G rows in the given
    units) and the objective unit ``objective`` c."""

    contact_scale: np.ndarray
    whitening: np.ndarray
    objective: float

    def _column_scale(self) -> np.ndarray:
        return np.repeat(self.contact_scale, 3)

    def scaled_Q(self, physical: GraspProblem) -> np.ndarray:
        """The equivalent problem's Q~ = S Q S / c."""
        s = self._column_scale()
        return physical.Q * np.outer(s, s) / self.objective

    def scaled_mu(self, physical: GraspProblem) -> np.ndarray:
        """The equivalent problem's friction coefficients: mu_i / s_i for the paraboloid, mu_i else."""
        return physical.mu / self.contact_scale ** (_power(physical.friction) - 1)

    def problem(self, physical: GraspProblem, wrench=None) -> EquivalentProblem:
        """The equivalent problem (for ``wrench``, default the physical problem's)."""
        s, c = self._column_scale(), self.objective
        contacts = tuple(
            Contact(k.position, k.normal, float(mu), k.tangent)  # validated already: no input range
            for k, mu in zip(physical.contacts, self.scaled_mu(physical))
        )
        G = np.linalg.solve(self.whitening, physical.G * s)
        wrench = physical.wrench if wrench is None else wrench
        scaled = EquivalentProblem(
            contacts,
            self.wrench(wrench),
            physical.friction,
            self.scaled_Q(physical),
            physical.q * s / c,
            grasp_matrix=G,
        )
        cone = physical.friction
        if isinstance(cone, Cone):
            # the smoothing eps is a force: the equivalent problem's must be eps / s (uniform s)
            eps = cone.smoothing * physical.force_scale / float(self.contact_scale[0])
            scaled = EquivalentProblem(
                contacts, scaled.wrench, Cone(eps / scaled.force_scale), scaled.Q, scaled.q, grasp_matrix=G
            )
        return scaled

    def wrench(self, wrench) -> np.ndarray:
        """Physical f_ext (..., 6) -> the equivalent problem's L^-1 f_ext."""
        w = np.asarray(wrench, dtype=float)
        return (
            np.linalg.solve(self.whitening, w[..., None])[..., 0] if w.ndim > 1 else np.linalg.solve(self.whitening, w)
        )

    def forces(self, scaled_x) -> np.ndarray:
        """x~ (..., 3m) -> physical forces x = S x~."""
        return np.asarray(scaled_x, dtype=float) * self._column_scale()

    def state(self, physical: GraspProblem, u) -> np.ndarray:
        """A physical state (x, y, z) -> the equivalent problem's (x~, y~, z~):
        x~ = S^-1 x, y~_i = s_i^p y_i / c, z~ = L' z / c."""
        x, y, z = split_state(physical, np.asarray(u, dtype=float))
        k = physical.friction.per_contact
        y_unit = np.repeat(self.contact_scale ** _power(physical.friction), k) / self.objective
        return join_state(x / self._column_scale(), y * y_unit, z @ self.whitening / self.objective)

    def physical_state(self, physical: GraspProblem, u_scaled) -> np.ndarray:
        """The inverse of ``state``."""
        x, y, z = split_state(physical, np.asarray(u_scaled, dtype=float))
        k = physical.friction.per_contact
        y_unit = np.repeat(self.contact_scale ** _power(physical.friction), k) / self.objective
        z_physical = np.linalg.solve(self.whitening.T, np.moveaxis(np.atleast_2d(z), -1, 0)).T * self.objective
        return join_state(self.forces(x), y / y_unit, z_physical.reshape(np.shape(z)))


# --- bounds from the data and the envelope ------------------------------------------------------
@dataclass(frozen=True)
class EnvelopeBounds:
    """What holds for every load of the envelope, from constructed feasible forces: the largest
    force norm of an optimum ``force``, per contact the largest friction multiplier ``multiplier``
    (m,) (of the model as given) and the largest tangential force ``tangential`` (m,)."""

    force: float
    multiplier: np.ndarray
    tangential: np.ndarray


# The LP of ``internal_force`` holds each contact's tangential force inside a regular polygon of
# this many sides inscribed in its friction circle (so that the polygon's margin is the circle's)
SQUEEZE_SIDES = 16
SQUEEZE_MIN_MARGIN = 1e-6  # below this friction margin (unit normals) a grasp does not squeeze
# the squeezes tried per load for Slater's multiplier bound, as shares of the interval of squeezes
# that hold it (cut at 4 times the load's own force over |w| past its start)
SLATER_SQUEEZES = (1 / 8, 1 / 4, 1 / 2, 3 / 4)
# the solutions of G x = -f tried per load (``_particular_maps``): the least-norm one, and for the
# paraboloid, whose limit |t|^2 <= mu n narrows as the force grows, ones that weigh tangential
# forces 10 and 100 times more than normal ones
PARTICULAR_WEIGHTS = {"paraboloid": (1.0, 0.1, 0.01), "pyramid": (1.0,), "cone": (1.0,)}


def _limit_cone(problem: GraspProblem) -> np.ndarray:
    """mu of a cone inside the model's feasible set (the pyramid's inscribed cone)."""
    friction = problem.friction
    return problem.mu * (np.cos(np.pi / friction.facets) if isinstance(friction, Pyramid) else 1.0)


def internal_force(problem: GraspProblem) -> np.ndarray:
    """The squeezing direction: an internal force w (G w = 0) chosen from the geometry alone (not
    the load) by a small linear program, each |w_it| <= r held by the polygon of SQUEEZE_SIDES
    sides inscribed in the circle of radius r (docs/float_model.md, "Bounds from the envelope"):

    - cone and pyramid: every w_in <= 1, maximising the smallest margin min_i (mu_i w_in - |w_it|)
      (mu_i of the cone inside the model), the rate at which a squeeze moves every contact inside;
    - paraboloid: every w_in >= 1, minimising s with |w_it| <= s sqrt(mu_i), so that the squeeze
      alpha w stays inside every paraboloid |t|^2 <= mu n for the longest range, alpha <= 1 / s^2.

    Raises ProblemError when the grasp cannot squeeze the object (a contact that nothing opposes,
    or contacts that do not span every wrench)."""
    if np.linalg.matrix_rank(problem.G) < 6:
        raise ProblemError("contacts: G has rank below 6 (the contacts cannot produce every wrench)")
    paraboloid = isinstance(problem.friction, Paraboloid)
    mu = _limit_cone(problem)
    # rows d_j . w_it - inset (normal_i w_in + slack_i s) <= 0 over the variables (w, s)
    normal, slack = (np.zeros_like(mu), np.sqrt(mu)) if paraboloid else (mu, -np.ones_like(mu))
    w = _squeeze_program(problem, normal, slack, paraboloid)
    if not paraboloid and _squeeze_margin(w, mu).min() < SQUEEZE_MIN_MARGIN:
        w = None
    if w is None:
        raise ProblemError(
            "contacts: no internal force presses every contact strictly inside its friction limit "
            "(the grasp cannot squeeze the object, so it cannot hold every load of an envelope)"
        )
    return w.ravel()


def _squeeze_program(problem: GraspProblem, normal: np.ndarray, slack: np.ndarray, paraboloid: bool):
    """The linear program of ``internal_force``: w (m, 3), or None when it has no solution."""
    m, n = problem.m, 3 * problem.m
    angles = 2 * np.pi * np.arange(SQUEEZE_SIDES) / SQUEEZE_SIDES
    inset = np.cos(np.pi / SQUEEZE_SIDES)
    rows = np.zeros((m, SQUEEZE_SIDES, n + 1))
    for i in range(m):
        rows[i, :, 3 * i] = np.cos(angles)
        rows[i, :, 3 * i + 1] = np.sin(angles)
        rows[i, :, 3 * i + 2] = -inset * normal[i]
        rows[i, :, n] = -inset * slack[i]
    normal_bound = (1.0, None) if paraboloid else (None, 1.0)
    result = linprog(
        np.r_[np.zeros(n), 1.0 if paraboloid else -1.0],
        A_ub=rows.reshape(-1, n + 1),
        b_ub=np.zeros(m * SQUEEZE_SIDES),
        A_eq=np.hstack([problem.G, np.zeros((6, 1))]),
        b_eq=np.zeros(6),
        bounds=[normal_bound if k % 3 == 2 else (None, None) for k in range(n)]
        + [(0.0, None) if paraboloid else (None, None)],
        method="highs",
    )
    return result.x[:n].reshape(m, 3) if result.status == 0 else None


def _squeeze_margin(w: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """mu_i w_in - |w_it| per contact (w: (m, 3))."""
    return mu * w[:, 2] - np.hypot(w[:, 0], w[:, 1])


def _ball_vertices() -> tuple[np.ndarray, float, float]:
    """32 unit vectors (an icosahedron's 12 vertices, first, and its 20 face centres) and the
    factors by which the 32 and the 12 must be stretched for their convex hull to contain the unit
    ball (1 / the hull's inradius)."""
    g = (1 + np.sqrt(5)) / 2
    ico = np.array([[0, a, b * g] for a in (-1, 1) for b in (-1, 1)], dtype=float)
    ico = np.vstack([ico, np.roll(ico, 1, axis=1), np.roll(ico, 2, axis=1)])
    ico /= np.linalg.norm(ico, axis=1, keepdims=True)
    faces = ico[ConvexHull(ico).simplices].sum(axis=1)
    points = np.vstack([ico, faces / np.linalg.norm(faces, axis=1, keepdims=True)])

    def stretch(vertices: np.ndarray) -> float:
        return 1.0 / float(-ConvexHull(vertices).equations[:, 3].max())

    return points, stretch(points), stretch(ico)


BALL_VERTICES, BALL_STRETCH, ICOSAHEDRON_STRETCH = _ball_vertices()


def envelope_vertices(envelope: LoadEnvelope, coarse: bool = False) -> np.ndarray:
    """The vertices (k, 6) of a polytope containing the envelope: every pair of a force vertex and
    a torque vertex, each ball replaced by the stretched 32-vertex polytope around it (``coarse``:
    the stretched icosahedron, 12 vertices) or, for a ball of radius 0, by its centre."""
    vertices, factor = (BALL_VERTICES[:12], ICOSAHEDRON_STRETCH) if coarse else (BALL_VERTICES, BALL_STRETCH)

    def ball(radius: float) -> np.ndarray:
        return factor * radius * vertices if radius > 0 else np.zeros((1, 3))

    forces, torques = ball(envelope.max_force), ball(envelope.max_torque)
    return np.hstack([np.repeat(forces, len(torques), axis=0), np.tile(torques, (len(forces), 1))])


@dataclass(frozen=True)
class _Margins:
    """The friction margins of x = p + alpha w (a lower bound of -g per contact): mu_i x_in - |x_it|^2
    for the paraboloid, mu_i x_in - |x_it| - offset for the cone inside the other models (offset:
    2 eps for the smoothed cone, whose -g is at least mu n - |t| - 2 eps)."""

    mu: np.ndarray
    paraboloid: bool
    offset: float

    def at(self, p: np.ndarray, w: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """(k, m) for the loads' particular forces p (3, k, m) (components first), the squeeze w
        (3, m) and the squeezes alpha (k,)."""
        x = p + alpha[:, None] * w[:, None, :]
        t2 = x[0] ** 2 + x[1] ** 2
        return self.mu * x[2] - (t2 if self.paraboloid else np.sqrt(t2) + self.offset)

    def interval(self, p: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per load, the squeezes alpha (lo, hi) whose margins are >= 0 at every contact: each
        contact's margin is concave in alpha, so its set is an interval, in closed form."""
        uv, vv, uu = w[0] * p[0] + w[1] * p[1], p[0] ** 2 + p[1] ** 2, w[0] ** 2 + w[1] ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.paraboloid:
                # mu (p_n + alpha w_n) - |v + alpha u|^2 >= 0: between the roots of a quadratic
                b, c = self.mu * w[2] - 2 * uv, self.mu * p[2] - vv
                disc = b**2 + 4 * uu * c
                q = (b + np.copysign(np.sqrt(np.maximum(disc, 0)), b)) / 2
                first, second = q / uu, -c / q
                lo = np.where(disc >= 0, np.fmin(first, second), np.inf)
                hi = np.where(disc >= 0, np.fmax(first, second), -np.inf)
            else:
                # A alpha + B >= |v + alpha u| with A > |u| (w's margin): alpha >= the larger root of
                # (A alpha + B)^2 = |v + alpha u|^2 (the other root, if any, is where -(A alpha + B) = |.|)
                A, B = self.mu * w[2], self.mu * p[2] - self.offset
                a2, b1, c0 = A**2 - uu, A * B - uv, B**2 - vv
                s = np.sqrt(np.maximum(b1**2 - a2 * c0, 0))
                lo = np.where(b1 <= 0, (s - b1) / a2, -c0 / (b1 + s))
                lo = np.where(np.isfinite(lo), lo, 0.0)  # b1 = s = 0: the root is 0
                hi = np.full_like(lo, np.inf)
        return lo.max(axis=1), hi.min(axis=1)


def _model_margins(problem: GraspProblem, envelope: LoadEnvelope) -> _Margins:
    friction = problem.friction
    if isinstance(friction, Paraboloid):
        return _Margins(problem.mu, True, 0.0)
    offset = 0.0
    if isinstance(friction, Cone):
        # the network's eps follows the load's force scale, at most the envelope's
        largest = max(problem.force_scale, envelope.max_force, envelope.max_torque / problem.length_scale)
        offset = 2 * friction.smoothing * largest
    return _Margins(_limit_cone(problem), False, offset)


class _Objective:
    """f(P f + alpha w) = f0 + f1 alpha + f2 alpha^2 / 2 for the loads f (k, 6) and a particular
    map P (3m, 6), computed in the loads' 6 dimensions."""

    def __init__(self, problem: GraspProblem, loads: np.ndarray, particular: np.ndarray, w: np.ndarray) -> None:
        Qw = problem.Q @ w
        self.f0 = np.sum((loads @ (0.5 * particular.T @ problem.Q @ particular)) * loads, axis=1)
        self.f0 += loads @ (particular.T @ problem.q)
        self.f1 = loads @ (particular.T @ Qw) + problem.q @ w
        self.f2 = float(w @ Qw)
        # the unconstrained minimum of f: -1/2 q'Q^-1 q
        self.minimum = -0.5 * float(problem.q @ np.linalg.solve(problem.Q, problem.q))

    def __call__(self, alpha: np.ndarray) -> np.ndarray:
        return self.f0 + alpha * (self.f1 + 0.5 * self.f2 * alpha)


def _slater_ratio(margins, objective, p, w, alpha) -> np.ndarray:
    """Per load and contact (k, m), (f(x_s) - min f) / margin_i(x_s) at x_s = p + alpha w."""
    gamma = margins.at(p, w, alpha)
    with np.errstate(divide="ignore"):
        ratio = np.where(gamma > 0, (objective(alpha) - objective.minimum)[:, None] / gamma, np.inf)
    return ratio


class _Candidates:
    """For every load f_v (k, 6), the feasible forces p_v + alpha w of one particular map: the
    interval (lo, hi) of squeezes that hold the load strictly (``held``, False where it is empty),
    and ``value``, the smallest objective over it (inf where not held)."""

    def __init__(self, problem, margins: _Margins, loads, particular, w, squeeze) -> None:
        # the loads' particular forces, components first: (3, k, m)
        self.p = np.matmul(loads, particular.reshape(problem.m, 3, 6).transpose(1, 2, 0))
        self.squeeze = squeeze
        lo, hi = margins.interval(self.p, squeeze)
        held = lo < hi
        lo, hi = np.where(held, lo, 0.0), np.where(held, hi, 1.0)  # the loads it does not hold are left out
        # the interval is cut at 4 times the load's own force over |w| past lo (the cone's is
        # unbounded), and kept strictly inside: its ends are roots computed in floating point
        scale = np.sqrt(np.sum(self.p**2, axis=(0, 2))) / np.linalg.norm(w) + np.abs(lo)
        hi = np.minimum(hi, lo + 4 * scale)
        self.lo, self.hi = lo + 1e-9 * scale, hi - 1e-9 * (scale + np.abs(hi))
        self.held = held & (self.lo < self.hi)
        self.objective = _Objective(problem, loads, particular, w)
        least = np.clip(-self.objective.f1 / self.objective.f2, self.lo, self.hi)
        self.value = np.where(self.held, self.objective(least), np.inf)

    def slater_ratios(self, margins: _Margins) -> np.ndarray:
        """Per load and contact (k, m), Slater's ratio at the best of the squeezes SLATER_SQUEEZES
        of the interval (any squeeze of it gives a valid bound; the choice only makes it
        tighter); inf where the load is not held."""
        span = self.hi - self.lo
        ratios = [
            _slater_ratio(margins, self.objective, self.p, self.squeeze, self.lo + s * span) for s in SLATER_SQUEEZES
        ]
        return np.where(self.held[:, None], _best_per_load(ratios), np.inf)


def _best_per_load(ratios: list[np.ndarray]) -> np.ndarray:
    """Of several (k, m) ratio arrays, per load (row) the one whose worst contact is smallest."""
    stack = np.stack(ratios)
    choice = np.argmin(stack.max(axis=2), axis=0)
    return stack[choice, np.arange(stack.shape[1])]


def _particular_maps(problem: GraspProblem) -> list[np.ndarray]:
    """For each weight kappa of the model's PARTICULAR_WEIGHTS, the linear map (3m, 6) from a load f to the
    solution of G x = -f that minimises sum_i |x_it|^2 + kappa x_in^2 (kappa = 1: the least-norm)."""
    maps = []
    for kappa in PARTICULAR_WEIGHTS[_model_key(problem.friction)]:
        inverse_weight = np.tile([1.0, 1.0, 1.0 / kappa], problem.m)
        spread = inverse_weight[:, None] * problem.G.T
        maps.append(-spread @ np.linalg.inv(problem.G @ spread))
    return maps


BALANCED = 1e-6  # a solver's forces for a load miss it by at most this share of its force scale, or are not used


def _pushed_inside(problem: GraspProblem, x: np.ndarray, w: np.ndarray) -> np.ndarray | None:
    """A solver's forces x for the problem's load (meeting it to the solver's tolerance) made to
    balance it exactly (the least change) and then moved along the internal force w until every
    contact is inside its friction limit; None when x misses the load by more than BALANCED.
    Along w a contact's g falls at least at the rate r_i: -max_j g_ij(w) for the pyramid (g is
    linear), mu_i w_in - |w_it| for the smoothed cone (|(t + a w_t, eps)| <= |(t, eps)| + a |w_t|);
    both positive for ``internal_force``'s w, and G w = 0 keeps the balance."""
    miss = problem.G @ x + problem.wrench
    if np.abs(miss).max() > BALANCED * problem.force_scale:
        return None
    x = x - problem.G.T @ np.linalg.solve(problem.G @ problem.G.T, miss)
    xc, wc = x.reshape(-1, 3), w.reshape(-1, 3)
    rate = (
        -problem.constraints.g(wc).max(axis=1)
        if isinstance(problem.friction, Pyramid)
        else _squeeze_margin(wc, problem.mu)
    )
    over = np.maximum(problem.constraints.g(xc).max(axis=1), 0.0)
    pushed = x + 2 * float(np.max(over / rate)) * w  # twice the push: rounding does not leave it on the limit
    return pushed if np.all(problem.constraints.g(pushed.reshape(-1, 3)) <= 0) else None


def _solved_objectives(problem: GraspProblem, margins: _Margins, loads, top: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The vertices' objectives ``top`` (from constructed feasible forces), each lowered to the
    objective of the reference solver's forces for that vertex (``_pushed_inside``) where those
    hold its load, the largest first, until the largest left is below one already lowered (only
    the largest counts). A cone vertex is solved with the envelope's largest smoothing
    (``margins.offset``), whose feasible set lies inside every envelope load's, so the convex
    combinations still hold."""
    from circuit.reference import approximate_forces

    top = top.copy()
    best = -np.inf
    for v in np.argsort(-top):
        if top[v] <= best:
            break
        vertex = problem.with_wrench(loads[v])
        if margins.offset > 0:
            vertex = vertex.with_friction(Cone(margins.offset / 2 / vertex.force_scale))
        x = approximate_forces(vertex)
        held = None if x is None else _pushed_inside(vertex, x, w)
        if held is not None:
            top[v] = min(top[v], float(0.5 * held @ problem.Q @ held + problem.q @ held))
        best = max(best, top[v])
    return top


def _candidates(problem: GraspProblem, margins: _Margins, loads: np.ndarray, w: np.ndarray) -> list[_Candidates]:
    """The constructed feasible forces p_v + alpha_v w at the vertices ``loads``, one set per
    particular map (``_particular_maps``)."""
    squeeze = np.ascontiguousarray(w.reshape(-1, 3).T)  # (3, m): components first, as the margins take them
    return [_Candidates(problem, margins, loads, particular, w, squeeze) for particular in _particular_maps(problem)]


def _solved_largest(problem: GraspProblem, margins: _Margins, envelope: LoadEnvelope, w: np.ndarray) -> float:
    """The largest objective over the vertices of the coarse polytope around the envelope
    (``envelope_vertices(coarse=True)``, 144 vertices instead of 1,024), each vertex's the
    reference solver's where it holds the load (``_solved_objectives``), else the construction's."""
    loads = envelope_vertices(envelope, coarse=True)
    top = np.min([c.value for c in _candidates(problem, margins, loads, w)], axis=0)
    return float(_solved_objectives(problem, margins, loads, top, w).max())


def envelope_bounds(
    problem: GraspProblem, envelope: LoadEnvelope | None = None, solve_vertices: bool = False
) -> EnvelopeBounds:
    """Bounds for every load of ``envelope`` (default the problem's design envelope), without a
    solver (docs/float_model.md, "Bounds from the envelope") unless ``solve_vertices``:

    - the envelope lies in a polytope whose vertices f_v pair vertices around the force ball with
      vertices around the torque ball; at each, x_v = p_v + alpha_v w is feasible (p_v a solution of
      G x = -f_v from ``_particular_maps``, w the squeezing direction of ``internal_force``, alpha_v
      in the closed-form interval of squeezes that keep every contact inside its friction limit);
      a load of the polytope is a convex combination of vertices, so the same combination of the
      x_v is feasible for it, with an objective at most max_v f(x_v) and margins at least the x_v's;
    - the force: 1/2 lam_min |x*|^2 - |q| |x*| <= f(x*) <= max_v f(x_v) (per vertex the feasible
      candidate of smallest objective);
    - the multipliers: from w' G' z* = 0 and stationarity, the balance
      sum_ij y*_ij (mu_i' w_in - d_ij . w_it) = w'(Q x* + q) (d_ij the constraint's tangential
      gradient: 2 t_i for the paraboloid, |d_ij| <= 1 else) bounds each y*_ij when every
      coefficient is positive (always for the cone and the pyramid, whose w has a positive
      margin); else Slater's bound y*_ij <= max_v (f(x_v) - min f) / margin_i(x_v) (per vertex
      the candidate of smallest ratio);
    - the tangential forces from the force bound and the friction limit;
    - with ``solve_vertices`` (cone and pyramid), the force bound is the smaller of that and the
      one from the reference solver's forces at the vertices of a coarser polytope
      (``_solved_largest``): a feasible x_v serves as well as a constructed one.

    Raises ProblemError when the grasp cannot squeeze the object, or when at some vertex no
    candidate keeps every contact inside its friction limit (the envelope is not shown to be held)."""
    envelope = problem.design_envelope if envelope is None else envelope
    w = internal_force(problem)
    loads = envelope_vertices(envelope)
    margins = _model_margins(problem, envelope)
    wc = w.reshape(-1, 3)
    candidates = _candidates(problem, margins, loads, w)
    top = np.min([c.value for c in candidates], axis=0)
    if not np.all(np.isfinite(top)):
        worst = loads[int(np.argmax(~np.isfinite(top)))]
        raise ProblemError(
            f"envelope: the grasp is not shown to hold every load of the envelope (|force| <= "
            f"{envelope.max_force:g} N, |torque| <= {envelope.max_torque:g} N m): near the load "
            f"{np.array2string(worst, precision=3)} no squeeze keeps every contact inside its friction "
            "limit (a smaller envelope, or contacts that press the object more squarely, may hold)"
        )
    eig = np.linalg.eigvalsh(problem.Q)
    lam_min, norm_q = float(eig[0]), float(np.linalg.norm(problem.q))
    largest = float(top.max())
    if solve_vertices and not margins.paraboloid:  # (the push inside, ``_pushed_inside``, needs a cone or facets)
        largest = min(largest, _solved_largest(problem, margins, envelope, w))
    force = (norm_q + np.sqrt(norm_q**2 + 2 * lam_min * largest)) / lam_min
    mu = problem.mu
    if margins.paraboloid:  # |t|^2 <= mu n and |t|^2 + n^2 <= force^2
        tangential = np.sqrt((np.sqrt(mu**4 + 4 * mu**2 * force**2) - mu**2) / 2)
    else:  # |t| <= mu n (the model lies inside the cone of mu) and |t|^2 + n^2 <= force^2
        tangential = mu * force / np.sqrt(1 + mu**2)
    coefficient = margins.mu * wc[:, 2] - np.hypot(wc[:, 0], wc[:, 1]) * (2 * tangential if margins.paraboloid else 1)
    if np.all(coefficient > 0):  # every term of the balance is >= 0, so each is at most the sum
        pull = float(np.linalg.norm(problem.Q @ w)) * force + abs(float(problem.q @ w))
        multiplier = pull / coefficient
    else:
        ratios = [c.slater_ratios(margins) for c in candidates]
        multiplier = _best_per_load(ratios).max(axis=0)
    return EnvelopeBounds(force, multiplier, tangential)


# --- the step rule ------------------------------------------------------------------------------
NETWORKS = ("improved", "paper")

# The rule's two factors per model, (x factor a, dual factor b): constants of the method, measured
# once on the seeded real grasps of benchmarks/convergence_benchmark.py (not per problem)
STEP_FACTORS = {"paraboloid": (1.0, 0.5), "pyramid": (0.25, 0.25), "cone": (0.25, 0.25)}


def check_network(network: str) -> str:
    if network not in NETWORKS:
        raise ProblemError(f"network: expected one of {', '.join(NETWORKS)}, got {network!r}")
    return network


@dataclass(frozen=True)
class Design:
    """A network made ready for a design envelope: the change of variables, the equivalent
    problem (for the physical problem's wrench), the steps (hx, hy, hz), the bounds it was made
    from (physical units) and bounds on the optimum's signals in the equivalent units for every
    envelope load, ``signal_bound`` = (largest |x~|, |y~|, |z~|, |g~|)."""

    network: str
    preconditioner: Preconditioner
    problem: EquivalentProblem
    steps: tuple[np.ndarray, np.ndarray, np.ndarray]
    bounds: EnvelopeBounds
    signal_bound: tuple[float, float, float, float]

    def scheme(self):
        from circuit.discrete import DiscreteScheme

        return DiscreteScheme(*self.steps)

    def equivalent(self, wrench) -> EquivalentProblem:
        """The equivalent problem for another physical wrench."""
        return self.problem.with_wrench(self.preconditioner.wrench(wrench))


def _model_key(friction) -> str:
    return "paraboloid" if isinstance(friction, Paraboloid) else "pyramid" if isinstance(friction, Pyramid) else "cone"


def _curvature_rows(physical: GraspProblem, pre: Preconditioner, bounds: EnvelopeBounds) -> np.ndarray:
    """kappa: the paraboloid's tangential curvature bound 2 y~_max per x row (0 for other rows)."""
    if not isinstance(physical.friction, Paraboloid):
        return np.zeros(3 * physical.m)
    y_max = bounds.multiplier * pre.contact_scale**2 / pre.objective
    return np.column_stack([2 * y_max, 2 * y_max, np.zeros(physical.m)]).ravel()


def _x_steps(Q: np.ndarray, curvature: np.ndarray, factor: float) -> np.ndarray:
    """hx_i = a / (sum_j |Q~_ij| + kappa_i): for fixed multipliers and a <= 1 the x update is a
    contraction (Gershgorin), and for a = 1, a diagonal Q and kappa = 0 the exact minimiser."""
    return factor / (np.abs(Q).sum(axis=1) + curvature)


def _row_curvatures(friction, mu: np.ndarray, hx: np.ndarray, tangential: np.ndarray) -> np.ndarray:
    """S_jj = J_j diag(hx) J_j' for every constraint row j of the model ``friction`` with the
    coefficients ``mu``: the pyramid's and the cone's gradient rows are fixed (|t/|t|| = 1), the
    paraboloid's (2 t, -mu) is bounded with |t| <= ``tangential``."""
    h = hx.reshape(len(mu), 3)
    if isinstance(friction, Paraboloid):
        return 4 * tangential**2 * np.maximum(h[:, 0], h[:, 1]) + mu**2 * h[:, 2]
    if isinstance(friction, Pyramid):
        k = friction.facets
        angles = 2 * np.pi * np.arange(k) / k
        inscribed = mu * np.cos(np.pi / k)
        return (
            np.cos(angles) ** 2 * h[:, :1] + np.sin(angles) ** 2 * h[:, 1:2] + (inscribed**2 * h[:, 2])[:, None]
        ).ravel()
    return np.maximum(h[:, 0], h[:, 1]) + mu**2 * h[:, 2]


def _trial_steps(physical: GraspProblem, pre: Preconditioner, bounds: EnvelopeBounds, factor: float):
    """The x steps and the row curvatures S_jj of the change of variables ``pre`` (whitening
    aside, which changes neither), from the scaled data without building the equivalent problem."""
    hx = _x_steps(pre.scaled_Q(physical), _curvature_rows(physical, pre, bounds), factor)
    return hx, _row_curvatures(physical.friction, pre.scaled_mu(physical), hx, bounds.tangential / pre.contact_scale)


def design(
    physical: GraspProblem,
    network: str = "improved",
    envelope: LoadEnvelope | None = None,
    unit: float = 1.0,
    bounds: EnvelopeBounds | None = None,
):
    """The network ``network`` ('improved' or 'paper') for every load of ``envelope`` (default the
    problem's design envelope); ``unit`` divides the global force unit (the float map is the same
    map for every unit: only its numbers scale, see scale invariance in docs/float_model.md);
    ``bounds`` are the envelope's bounds when already built for this problem and envelope (a
    design's ``bounds``: they do not depend on the unit), else built here.

    'paper' keeps G (torque rows in units of the grasp's size) and one force unit for all contacts;
    'improved' gives each contact its own force unit and whitens G. Both take the step rule:
    hx from ``_x_steps``, hy_j = min(1, b / S_jj) (Jacobi on the constraint rows, the objective unit
    c chosen so that the largest S_jj is 1), hz = b / lambda_max(G~ H G~') (= b once whitened)."""
    check_network(network)
    bounds = envelope_bounds(physical, envelope) if bounds is None else bounds
    m, p = physical.m, _power(physical.friction)
    a, b = STEP_FACTORS[_model_key(physical.friction)]
    improved = network == "improved"
    if improved and not isinstance(physical.friction, Cone):
        # per-contact units equalising the contacts' row curvatures: S_jj scales as s_i^(-2p)
        rows = _trial_steps(physical, Preconditioner(np.ones(m), np.eye(6), 1.0), bounds, a)[1]
        rows = rows.reshape(m, -1).max(axis=1)
        relative = (rows / rows.max()) ** (1 / (2 * p))
    else:
        relative = np.ones(m)
    s = bounds.force / unit * relative
    # the objective unit: S_jj scales as c, so c = 1 / max S_jj makes the largest row curvature 1
    c = 1.0 / float(_trial_steps(physical, Preconditioner(s, np.eye(6), 1.0), bounds, a)[1].max())
    if improved:
        hx = _trial_steps(physical, Preconditioner(s, np.eye(6), c), bounds, a)[0]
        G = physical.G * np.repeat(s, 3)
        try:
            whitening = np.linalg.cholesky((G * hx) @ G.T)
        except np.linalg.LinAlgError:
            raise ProblemError("contacts: G has rank below 6 (the contacts cannot produce every wrench)") from None
    else:
        length = physical.length_scale
        whitening = np.diag([1.0, 1, 1, length, length, length])
    pre = Preconditioner(s, whitening, c)
    eq = pre.problem(physical)
    hx, rows = _trial_steps(physical, pre, bounds, a)
    hy = np.minimum(1.0, b / rows)
    hz = np.full(6, b / float(np.linalg.eigvalsh((eq.G * hx) @ eq.G.T).max()))
    return Design(network, pre, eq, (hx, hy, hz), bounds, _signal_bounds(physical, pre, eq, bounds, hx))


def _signal_bounds(physical, pre: Preconditioner, eq, bounds: EnvelopeBounds, hx):
    """Bounds of |x~|, |y~|, |z~| and |g~| at an optimum, from the physical bounds: z~ solves
    G~ H G~' z~ = G~ H (Q~ x~ + q~ + J~'y~), so |z~| <= |(G~HG~')^-1 G~ H^1/2| |H^1/2 (...)|."""
    x_max = float(np.max(bounds.force / pre.contact_scale))
    k = physical.friction.per_contact
    y_max = float(np.max(bounds.multiplier * pre.contact_scale ** _power(physical.friction) / pre.objective))
    t_max = np.repeat(bounds.tangential / pre.contact_scale, 3)
    gradient = (2 * t_max if isinstance(physical.friction, Paraboloid) else 1.0) + np.repeat(eq.mu, 3)
    pull = np.abs(eq.Q).sum(axis=1) * x_max + np.abs(eq.q) + k * y_max * gradient
    M = (eq.G * hx) @ eq.G.T
    z_max = float(np.linalg.norm(np.linalg.solve(M, eq.G * np.sqrt(hx)), 2) * np.sqrt(np.sum(hx * pull**2)))
    mu = float(eq.mu.max())
    g_max = x_max**2 + mu * x_max if isinstance(physical.friction, Paraboloid) else (1 + mu) * x_max
    return x_max, y_max, z_max, g_max
