"""Magnitude scaling of a physical grasp problem into the number range, as on an analog computer
(docs/mathematics.md section 6), and the step rule for the scaled problem.

Forces are measured in units of a reference force s, lengths in units of a reference length L,
and the objective is divided by c = lambda_max(Q) so that Q's entries are at most 1:

    x = s x~,   p = L p~,   f_ext = D s f~  with D = diag(1, 1, 1, L, L, L)
    Q~ = Q / c,  q~ = q / (c s),  G~ = D^-1 G (the grasp matrix of the scaled positions)
    paraboloid: mu~ = mu / s  (g~(x~) = g(s x~) / s^2: the model is not homogeneous)
    pyramid:    mu~ = mu      (g~(x~) = g(s x~) / s)

The scaled problem is an ordinary ``GraspProblem`` whose optimum is exactly x* / s, so the float
discrete map run on it is the map the core runs. Its multipliers are y~ = y / c (paraboloid) or
y / (c s) (pyramid) and z~ = D z / (c s).

The reference force is chosen so that the largest force of the optimum is a share of the
format's range (``OPTIMUM_SHARES``, largest first, while the estimated resolution improves), and
then checked: the float map, run from the cold start with the scheme chosen for the scaled
problem, must keep every signal (states, residuals, constraint values) within ``PEAK_SHARE`` of
the range. The pyramid's dynamics scale
with s; the paraboloid's do not (its g mixes |t|^2 with n, its y does not scale), and a smaller
share (larger s) often tames its transient. A problem that fits at no share is refused with the
format that would hold it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from circuit.discrete import DiscreteScheme, NoStableScheme, choose_scheme
from circuit.envelope import LoadEnvelope
from circuit.errors import InputError
from circuit.friction import Paraboloid, Pyramid
from circuit.network import join_state, split_state
from circuit.preconditioning import Preconditioner
from circuit.problem import Contact, GraspProblem, ProblemError
from fixedpoint.envelope_units import NO_LIMITS, CoreLimits, rails_from_bounds, raw_envelope
from fixedpoint.qformat import FormatError, QFormat, suggest_format

# largest optimal force as a share of the range, tried in turn (more of the range first: finer
# resolution); the paraboloid's transient grows faster than its optimum as s shrinks, so it often
# takes a smaller share
OPTIMUM_SHARES = (1 / 16, 1 / 32, 1 / 64, 1 / 128, 1 / 256)
PEAK_SHARE = 1 / 2  # largest signal along the cold-start transient, as a share of the range


@dataclass(frozen=True)
class Scaling:
    """Reference force ``force`` (s), reference length ``length`` (L), objective scale
    ``objective`` (c); all positive, in the physical problem's units."""

    force: float
    length: float
    objective: float

    def __post_init__(self):
        for name in ("force", "length", "objective"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"{name}: the scale must be a finite number > 0, got {value!r}")

    def _torque_rows(self):
        return np.array([1.0, 1.0, 1.0, self.length, self.length, self.length])

    def problem(self, physical: GraspProblem) -> GraspProblem:
        """The scaled problem (same contacts' frames, scaled positions, mu, wrench, Q, q)."""
        homogeneous = not isinstance(physical.friction, Paraboloid)
        contacts = tuple(
            Contact.make(c.position / self.length, c.normal, c.mu if homogeneous else c.mu / self.force, c.tangent)
            for c in physical.contacts
        )
        return GraspProblem(
            contacts,
            self.wrench(physical.wrench),
            physical.friction,
            physical.Q / self.objective,
            physical.q / (self.objective * self.force),
        )

    def wrench(self, wrench) -> np.ndarray:
        """Physical f_ext (6,) -> scaled f~ (also for a batch (..., 6))."""
        return np.asarray(wrench, dtype=float) / (self._torque_rows() * self.force)

    def forces(self, scaled_x) -> np.ndarray:
        """Scaled forces x~ -> physical forces x = s x~."""
        return np.asarray(scaled_x, dtype=float) * self.force

    def state(self, physical: GraspProblem, u) -> np.ndarray:
        """A physical state u = (x, y, z) -> the scaled problem's state."""
        x, y, z = split_state(physical, np.asarray(u, dtype=float))
        y_scale = self.objective if isinstance(physical.friction, Paraboloid) else self.objective * self.force
        return join_state(x / self.force, y / y_scale, z * self._torque_rows() / (self.objective * self.force))


@dataclass(frozen=True)
class ScaledSetup:
    """A physical problem made ready for a format: its scaling, the scaled problem, the step
    scheme for it, the scaled optimum, and the largest signal of the cold-start transient."""

    physical: GraspProblem
    scaling: Scaling | Preconditioner  # the paper's uniform units, or the improved network's change of variables
    problem: GraspProblem
    scheme: DiscreteScheme
    u_star: np.ndarray | None  # None for a setup from the envelope alone (design_for_format)
    peak: float
    limits: CoreLimits = NO_LIMITS  # rails and envelope in the core's units (design_for_format's)


def optimum_state(physical: GraspProblem) -> np.ndarray:
    """The physical optimum as a state (x, y, z), from ``circuit.reference.reference_solve``
    (needs the ``reference`` extra, Clarabel); FormatError when there is none to scale by."""
    from circuit.reference import reference_solve

    solution = reference_solve(physical)
    if not solution.success:
        raise FormatError(f"problem: no optimum to scale by ({solution.status}: the grasp may not resist the wrench)")
    return solution.state


def scale_for_format(physical: GraspProblem, frac_bits: int, u_star=None, transient_steps: int = 5000) -> ScaledSetup:
    """Scale ``physical`` into the 32-bit format with ``frac_bits`` fraction bits and choose its
    steps (``circuit.discrete.choose_scheme`` on the scaled problem, whose cold-start run also
    gives the transient's peak).

    ``u_star`` is the physical optimum as a state (x, y, z); by default it comes from
    ``circuit.reference.reference_solve`` (needs the ``reference`` extra, Clarabel).
    Raises FormatError naming a format that fits when the signals cannot be placed in range, and
    circuit.discrete.NoStableScheme when no step settles the map at any scale.
    """
    fmt = QFormat(frac_bits)
    u_star = np.asarray(optimum_state(physical) if u_star is None else u_star, dtype=float)
    largest_force = float(np.abs(split_state(physical, u_star)[0]).max())
    largest_force = largest_force if largest_force > 0 else physical.force_scale
    objective = float(np.linalg.eigvalsh(physical.Q).max())
    failure: NoStableScheme | None = None
    best: ScaledSetup | None = None
    smallest_peak, best_cost = np.inf, np.inf
    for share in OPTIMUM_SHARES:
        scaling = Scaling(largest_force / (share * fmt.range), physical.length_scale, objective)
        problem = scaling.problem(physical)
        scaled_star = scaling.state(physical, u_star)
        try:
            choice = choose_scheme(problem, scaled_star, max_steps=transient_steps, peak_limit=PEAK_SHARE * fmt.range)
        except NoStableScheme as err:
            smallest_peak, failure = min(smallest_peak, err.smallest_peak), err
            if best is not None:
                break
            continue
        # the map stops moving once every |h r| rounds to zero, i.e. within about 1 / (2 h_min) LSBs
        # of residual: that over the optimum's size estimates the relative error
        h_min = min(float(np.min(steps)) for steps in choice.scheme.per_integrator(problem))
        cost = (1 / (2 * h_min) + 1) / share
        if cost >= best_cost:
            break
        best, best_cost = ScaledSetup(physical, scaling, problem, choice.scheme, scaled_star, choice.peak), cost
        if not isinstance(physical.friction, Paraboloid):
            break  # homogeneous: the same scheme at every share, so a smaller share only costs resolution
    if best is not None:
        return best
    if np.isfinite(smallest_peak):
        raise FormatError(
            f"problem: its signals reach at least {smallest_peak:.4g} after scaling, beyond "
            f"{PEAK_SHARE:g} of the range +-{fmt.range:.4g} of {fmt.name}"
            f"{suggest_format(smallest_peak / PEAK_SHARE)}"
        )
    if failure is None:  # every share's scheme had an infinite cost (a zero step)
        raise NoStableScheme("problem: no step settles the map at any scale", smallest_peak)
    raise failure


# --- setup from the data and the envelope alone (docs/float_model.md, "The improved network") ----
DESIGN_SHARE = 1 / 4  # the envelope's bound on every optimum signal, as a share of the range


def design_for_format(
    physical: GraspProblem, frac_bits: int, network: str = "improved", momentum: bool = False
) -> ScaledSetup:
    """The network ``network`` ('improved' or 'paper', ``circuit.preconditioning.design``) made for
    the 32-bit format with ``frac_bits`` fraction bits and every load of the problem's design
    envelope, without a solver: the global force unit puts the envelope's bounds on the optimum's
    forces and constraint values at DESIGN_SHARE of the range. The multipliers' bounds are far
    looser (docs/float_model.md, "In fixed point, measured") and would cost most of the resolution,
    so they do not set the unit: a multiplier that reaches the rail is clipped and counted by the
    core as a saturation, which the result reports. The setup's ``scaling`` is the
    ``Preconditioner`` (its ``wrench`` and ``forces`` convert to and from the core's units) and
    its ``u_star`` is None. With ``momentum`` the steps are the constant-step momentum map's
    (``circuit.acceleration.accelerated(made, constant=True)``, the pyramid only: ProblemError
    for other models). Raises FormatError when the bounds cannot be placed in range."""
    from circuit.preconditioning import design

    if momentum and not isinstance(physical.friction, Pyramid):
        raise ProblemError(
            f"friction: the core's momentum has constant steps for the pyramid only, not {physical.friction.name!r}"
        )
    fmt = QFormat(frac_bits)
    try:
        first = design(physical, network)
    except ValueError as err:
        raise FormatError(str(err)) from None
    x_max, _, _, g_max = first.signal_bound
    limit = DESIGN_SHARE * fmt.range
    # x~ scales as 1 / unit, g~ as 1 / unit^p (p = 2 for the paraboloid, 1 otherwise)
    p = 2 if isinstance(physical.friction, Paraboloid) else 1
    chosen = design(physical, network, unit=min(limit / x_max, (limit / g_max) ** (1 / p)), bounds=first.bounds)
    x_max, _, _, g_max = chosen.signal_bound
    peak = max(x_max, g_max)
    if not np.isfinite(peak) or peak > fmt.range:
        raise FormatError(
            f"problem: the envelope's force bound {peak:.4g} does not fit the range +-{fmt.range:.4g} of "
            f"{fmt.name}{suggest_format(peak / DESIGN_SHARE)}"
        )
    limits = design_limits(chosen, physical.design_envelope, fmt)
    scheme = momentum_steps(chosen) if momentum else chosen.scheme()
    return ScaledSetup(physical, chosen.preconditioner, chosen.problem, scheme, None, peak, limits)


def momentum_steps(made) -> DiscreteScheme:
    """The constant steps (hx, hy, hz) of a design's momentum map, as the core runs them."""
    from circuit.acceleration import accelerated

    steps = accelerated(made, constant=True).constant
    assert steps is not None  # constant=True always sets them
    return steps


RAIL_FACTOR = 2.0  # rails at this multiple of the envelope's bounds on the optimum's y and |z|


def design_limits(made, envelope: LoadEnvelope, fmt: QFormat) -> CoreLimits:
    """The core's rails and envelope for a design (``circuit.preconditioning.Design``) made for
    ``envelope``, from its bounds alone: every multiplier's rail at RAIL_FACTOR times the envelope's bound on y~, every
    z's at RAIL_FACTOR times the bound on |z~| (within the format's range), so that no optimum of
    the envelope touches a rail and a load beyond it cannot wind the integrators up. The core's
    envelope test compares the force and torque parts of its input L^-1 f_ext with their largest
    values over the physical envelope (|A_ff| F + |A_ft| T and |A_tf| F + |A_tt| T for
    A = L^-1 in blocks, spectral norms): no load of the envelope is reported outside, and every
    load reported outside is outside; a load just beyond the envelope may pass unreported (the
    rails still hold it)."""
    _, y_max, z_max, _ = made.signal_bound
    rail_y, rail_z = rails_from_bounds(RAIL_FACTOR * y_max, RAIL_FACTOR * z_max, fmt, made.problem.n_g)
    inverse = np.linalg.inv(made.preconditioner.whitening)
    norms = np.array([[np.linalg.norm(inverse[r : r + 3, c : c + 3], 2) for c in (0, 3)] for r in (0, 3)])
    largest = norms @ np.array([envelope.max_force, envelope.max_torque])
    return CoreLimits(rail_y, rail_z, raw_envelope(largest, fmt))
