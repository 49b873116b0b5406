"""The core's dual map set up from a grasp's data and design envelope alone (no reference solve):
the force unit, the rails and the envelope test (docs/fixedpoint.md, "The dual map").

With Q = d I and q = 0 the objective is divided by d, so the scaled problem has Q = I; then
``circuit.preconditioning.envelope_bounds`` gives, for every load of the envelope, F* >= |x*| and
per contact a bound on the friction multipliers whose largest, Y, bounds their sum too: the
balance sum_ij y*_ij c_ij = w'x* (docs/float_model.md, "Bounds from the envelope", item 6) has
every c_ij >= min_i c_i > 0 for the pyramid, so sum_ij y*_ij <= |w| F* / min_i c_i = max_i of the
per-contact bounds. At the optimum G~'z~* = x* + n*, n*_i = sum_j y*_ij N_ij with
|N_ij| = sqrt(1 + c_i^2), and the rows of G~ are orthonormal, so

    |z~*| <= Z = F* + Y sqrt(1 + c_max^2).

For the paraboloid |t|^2 <= mu n (y_i* its one multiplier per contact, bounded by Y_i from the same
envelope bounds, and |t_i*| by their tangential bound T_i): n*_i = y_i* (2 t_i*, -mu_i), of length
at most Y_i sqrt(4 T_i^2 + mu_i^2), so

    |z~*| <= Z = F* + sqrt(sum_i Y_i^2 (4 T_i^2 + mu_i^2)),

in physical force units (y is a pure number with Q = I; mu and T are forces): the force unit then
divides mu, which the scaled problem's paraboloid carries as mu_i / unit (``Scaling.problem``).

The plain map is Fejer-monotone (docs/float_model.md, "The dual network"): from z = 0,
|z_k - z~*| <= |z~*|, so every |z_k|, and with it every |v| = |G~'z|, |x| <= |v| and |f~| <= F*,
stays within 2 Z. The unit puts 2 Z at DUAL_SHARE of the format's range, and every z's rail at
RAIL_FACTOR times 2 Z (a margin for momentum, whose overshoot is not bounded by the argument;
the core counts every clamp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from circuit.dual_network import DualNetwork, dual_network
from circuit.envelope import LoadEnvelope
from circuit.friction import Paraboloid
from circuit.problem import GraspProblem
from fixedpoint.dual_model import DualFixedProblem, dual_facets
from fixedpoint.envelope_units import CoreLimits, envelope_bounds
from fixedpoint.qformat import Q_MAX, FormatError, QFormat
from fixedpoint.scaling import Scaling

DUAL_SHARE = 1 / 4  # the bound 2 Z on the plain map's |z| from the cold start, as a share of the range
RAIL_FACTOR = 2.0  # every z's rail at this multiple of 2 Z


@dataclass(frozen=True)
class DualBounds:
    """Physical bounds for every load of the envelope (Q = I after dividing by d): ``force`` F*,
    ``multipliers`` Y (the pyramid's bound on sum_ij y*_ij, the paraboloid's largest y_i* bound)
    and ``z`` Z (a bound on |z~*|)."""

    force: float
    multipliers: float
    z: float


def dual_bounds(physical: GraspProblem) -> DualBounds:
    """F*, Y and Z (module docstring) from the envelope alone; ProblemError (from
    ``circuit.dual_network``) for a problem the dual map does not solve."""
    from circuit.preconditioning import envelope_bounds as problem_bounds

    facets = dual_facets(physical)  # the core's dual maps run the pyramid and the paraboloid
    dual_network(physical)  # refuses Q != d I, q != 0 and a G of rank below 6
    d = float(physical.Q[0, 0])
    unit_objective = GraspProblem(
        physical.contacts, physical.wrench, physical.friction, physical.Q / d, physical.q, physical.design_envelope
    )
    bounds = problem_bounds(unit_objective)
    force = float(bounds.force)
    if facets == 0:
        mu, multiplier = np.asarray(physical.mu, dtype=float), np.asarray(bounds.multiplier, dtype=float)
        normals = multiplier * np.sqrt(4 * np.asarray(bounds.tangential) ** 2 + mu**2)
        return DualBounds(force, float(np.max(multiplier)), force + float(np.linalg.norm(normals)))
    largest = float(np.max(bounds.multiplier))
    c_max = float(np.max(physical.mu)) * np.cos(np.pi / facets)
    return DualBounds(force, largest, force + largest * float(np.sqrt(1 + c_max**2)))


@dataclass(frozen=True)
class DualSetup:
    """A physical problem made ready for the core's dual map: the uniform units ``scaling``, the
    scaled problem (Q = I), its dual network, the raw constants, the rails and envelope test in
    the core's units, and the bounds they came from."""

    physical: GraspProblem
    scaling: Scaling
    problem: GraspProblem
    network: DualNetwork
    fixed: DualFixedProblem
    limits: CoreLimits
    bounds: DualBounds


def design_dual(
    physical: GraspProblem, frac_bits: int, momentum: bool = False, bounds: DualBounds | None = None
) -> DualSetup:
    """The dual map for the format with ``frac_bits`` fraction bits and every load of the problem's
    design envelope, from the envelope's bounds alone (module docstring; ``bounds`` replaces them,
    for a study of how tight they need to be); ``momentum`` runs the core's momentum. FormatError
    naming the field when a constant does not fit."""
    fmt = QFormat(frac_bits)
    bounds = dual_bounds(physical) if bounds is None else bounds
    path = 2 * bounds.z
    if not (np.isfinite(path) and path > 0):
        raise FormatError(f"problem: the envelope's bound on |z| is {path:.4g}, not a finite positive number")
    scaling = Scaling(path / (DUAL_SHARE * fmt.range), physical.length_scale, float(physical.Q[0, 0]))
    problem, network = scaled_network(physical, scaling)
    fixed = DualFixedProblem.from_network(network, frac_bits, momentum)
    return DualSetup(
        physical, scaling, problem, network, fixed, dual_limits(scaling, physical.design_envelope, fmt), bounds
    )


def scaled_network(physical: GraspProblem, scaling: Scaling) -> tuple[GraspProblem, DualNetwork]:
    """The scaled problem and its dual network. The paraboloid's scaled mu_i / unit, and its scaled
    wrench, can lie below what a problem accepts (circuit.limits), though the core holds them: its
    scaled problem has the scaled lengths and objective but the physical mu_i and forces, and the
    network, whose weights do not depend on the force unit, carries mu_i / unit (the core's wrench
    is ``scaling.wrench`` of the physical one)."""
    if not isinstance(physical.friction, Paraboloid):
        problem = scaling.problem(physical)
        return problem, dual_network(problem)
    problem = Scaling(1.0, scaling.length, scaling.objective).problem(physical)
    return problem, replace(dual_network(problem), mu=np.asarray(physical.mu, dtype=float) / scaling.force)


def dual_limits(scaling: Scaling, envelope: LoadEnvelope, fmt: QFormat) -> CoreLimits:
    """No multiplier rails, every z's rail at RAIL_FACTOR DUAL_SHARE of the range (RAIL_FACTOR
    times the bound 2 Z in the core's units), and the envelope on the load in the core's units
    (the core whitens it itself)."""
    rail_z = np.full(6, min(math.ceil(RAIL_FACTOR * DUAL_SHARE * Q_MAX), Q_MAX), dtype=np.int64)
    return CoreLimits(np.zeros(0, np.int64), rail_z, envelope_bounds(envelope, scaling.force, scaling.length, fmt))
