"""Magnitude scaling of a physical grasp problem into the number range, as on an analog computer
(SPEC.md section 4), and the step rule for the scaled problem.

Forces are measured in units of a reference force s, lengths in units of a reference length L,
and the objective is divided by c = lambda_max(Q) so that Q's entries are at most 1:

    x = s x~,   p = L p~,   f_ext = D s f~  with D = diag(1, 1, 1, L, L, L)
    Q~ = Q / c,  q~ = q / (c s),  G~ = D^-1 G (the grasp matrix of the scaled positions)
    paraboloid: mu~ = mu / s  (g~(x~) = g(s x~) / s^2: the model is not homogeneous)
    pyramid:    mu~ = mu      (g~(x~) = g(s x~) / s)

The scaled problem is an ordinary ``GraspProblem`` whose optimum is exactly x* / s, so the float
discrete map run on it is the map the core runs. Its multipliers are y~ = y / c (paraboloid) or
y / (c s) (pyramid) and z~ = D z / (c s).

The reference force is chosen so that the largest force of the optimum is ``OPTIMUM_SHARE`` of
the format's range, and then checked: the float map, run from the cold start with the scheme
chosen for the scaled problem, must keep every signal (states, residuals, constraint values)
within ``PEAK_SHARE`` of the range. Since the paraboloid's dynamics are not homogeneous, the
check is repeated after rescaling by the measured peak; a problem that still does not fit is
refused with the format that would hold it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from circuit.discrete import DiscreteScheme, choose_scheme
from circuit.friction import Paraboloid
from circuit.network import join_state, split_state
from circuit.problem import Contact, GraspProblem
from fixedpoint.qformat import FormatError, QFormat, suggest_format

OPTIMUM_SHARE = 1 / 16  # largest optimal force, as a share of the range
PEAK_SHARE = 1 / 2  # largest signal along the cold-start transient, as a share of the range
RESCALE_ATTEMPTS = 6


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
                raise ValueError(f"{name}: the scale must be a finite number > 0, got {value!r}")

    def _torque_rows(self):
        return np.array([1.0, 1.0, 1.0, self.length, self.length, self.length])

    def problem(self, physical: GraspProblem) -> GraspProblem:
        """The scaled problem (same contacts' frames, scaled positions, mu, wrench, Q, q)."""
        homogeneous = not isinstance(physical.friction, Paraboloid)
        contacts = tuple(
            Contact.make(c.position / self.length, c.normal, c.mu if homogeneous else c.mu / self.force, c.tangent)
            for c in physical.contacts)
        return GraspProblem(contacts, self.wrench(physical.wrench), physical.friction,
                            physical.Q / self.objective, physical.q / (self.objective * self.force))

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
    scaling: Scaling
    problem: GraspProblem
    scheme: DiscreteScheme
    u_star: np.ndarray
    peak: float


def scale_for_format(physical: GraspProblem, frac_bits: int, u_star=None, transient_steps: int = 5000) -> ScaledSetup:
    """Scale ``physical`` into the 32-bit format with ``frac_bits`` fraction bits and choose its
    steps (``circuit.discrete.choose_scheme`` on the scaled problem, whose cold-start run also
    gives the transient's peak).

    ``u_star`` is the physical optimum as a state (x, y, z); by default it comes from
    ``circuit.reference.reference_solve`` (needs the ``reference`` extra, Clarabel).
    Raises FormatError naming a format that fits when the signals cannot be placed in range.
    """
    fmt = QFormat(frac_bits)
    if u_star is None:
        from circuit.reference import reference_solve

        solution = reference_solve(physical)
        if not solution.success:
            raise FormatError(f"problem: no optimum to scale by ({solution.status}: the grasp may not resist the wrench)")
        u_star = solution.state
    u_star = np.asarray(u_star, dtype=float)
    largest_force = float(np.abs(split_state(physical, u_star)[0]).max())
    objective = float(np.linalg.eigvalsh(physical.Q).max())
    force = (largest_force if largest_force > 0 else physical.force_scale) / (OPTIMUM_SHARE * fmt.range)
    for attempt in range(RESCALE_ATTEMPTS):
        scaling = Scaling(force, physical.length_scale, objective)
        problem = scaling.problem(physical)
        scaled_star = scaling.state(physical, u_star)
        choice = choose_scheme(problem, scaled_star, max_steps=transient_steps)
        peak = choice.peak
        if peak <= PEAK_SHARE * fmt.range:
            return ScaledSetup(physical, scaling, problem, choice.scheme, scaled_star, peak)
        # g grows as 1/s^2 for the paraboloid (as 1/s for the pyramid): move s so the peak lands
        # near a quarter of the range
        excess = peak / (fmt.range / 4) if np.isfinite(peak) else 16.0
        force *= np.sqrt(excess) if isinstance(physical.friction, Paraboloid) else excess
    raise FormatError(f"problem: its signals reach {peak:.4g} after scaling, beyond {PEAK_SHARE:g} of the range "
                      f"+-{fmt.range:.4g} of {fmt.name}{suggest_format(peak / PEAK_SHARE)}")
