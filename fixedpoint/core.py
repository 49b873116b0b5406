"""The fixed-point solver on a physical problem: scaling, constants and steps computed in Python,
the network run by the C core (through ``fixedpoint.binding``), forces handed back in physical
units. This is the control-loop use of docs/mathematics.md section 7:

    solver = FixedPointSolver(problem)          # scale, choose steps, quantise, gfo_init
    result = solver.solve()                     # cold start, run to convergence
    for wrench in loads:                        # every control tick:
        solver.set_wrench(wrench)               #   the new load
        result = solver.run(max_steps=20)       #   a few steps from the previous state
        result.forces                           #   physical contact forces (m, 3), [t1, t2, n]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from circuit.errors import InputError, InputTypeError
from circuit.friction import Pyramid
from circuit.problem import GraspProblem
from fixedpoint.binding import COMPILED_FRAC_BITS, MAX_CONTACTS, CCore, check_compiled_format, lib
from fixedpoint.constants import FixedPointProblem, prepare_setup
from fixedpoint.dual_model import DualFixedProblem
from fixedpoint.dual_setup import DualSetup
from fixedpoint.scaling import ScaledSetup

DEFAULT_MAX_STEPS = 100_000
# The core's momentum is on by default for the pyramid up to this many contacts. Measured on the
# pyramid:20 grasps of benchmarks/convergence_benchmark.py (docs/performance.md): with it the core
# converges on every grasp of m = 3 to 16, mostly in less time than without; at m = 30 it ends on
# 3 of 15 grasps in an oscillation of the integer map that the convergence test does not accept,
# where the float map with the same steps settles (docs/fixedpoint.md, "Momentum").
MOMENTUM_DEFAULT_CONTACTS = 16


def default_momentum(problem: GraspProblem) -> bool:
    """Whether the envelope setup of ``problem`` runs the core's momentum by default."""
    return isinstance(problem.friction, Pyramid) and problem.m <= MOMENTUM_DEFAULT_CONTACTS


# The dual map's default tolerance, in LSBs of its gradient z+ - z^: its step is 1, and the gradient
# of the settled integer map cycles within one LSB (docs/fixedpoint.md, "The dual map")
DUAL_TOLERANCE = 1


def deadband(fixed: FixedPointProblem | DualFixedProblem) -> int:
    """The default convergence tolerance, in LSBs of the increment: the map settles in a limit
    cycle whose residuals are about one LSB, and an integrator's increment is its step h times its
    residual, so the increments cycle within about h LSBs; no test tighter than
    ceil(h_max) + 1 LSBs can be relied upon to pass (h_max the largest x or z step; hy <= 1).
    The dual map's is DUAL_TOLERANCE."""
    if isinstance(fixed, DualFixedProblem):
        return DUAL_TOLERANCE
    largest = int(max(fixed.step_x.max(), fixed.step_z.max()))
    return -(-largest // fixed.format.one) + 1


@dataclass(frozen=True)
class FixedPointResult:
    """How a run ended. ``status``: 'converged', 'max_steps' or 'saturated'; ``forces`` (m, 3)
    physical contact-frame forces; ``last_residual`` the largest increment of the last step in
    LSBs (see gfo_run in gfo.h); ``format`` the number format's name (e.g. 'Q7.24')."""

    status: str
    message: str
    steps: int
    saturations: int
    last_residual: int
    forces: np.ndarray
    format: str

    @property
    def success(self) -> bool:
        return self.status == "converged"


def _check_core_problem(problem) -> None:
    """What the compiled core can take, refused before any scaling (its limits named)."""
    if not isinstance(problem, GraspProblem):
        raise InputTypeError(f"problem: expected a circuit.problem.GraspProblem, got {type(problem).__name__}")
    if problem.m > MAX_CONTACTS:
        raise InputError(f"contacts: {problem.m} contacts exceed the C core's GFO_MAX_CONTACTS = {MAX_CONTACTS}")
    facets, limit = getattr(problem.friction, "facets", 0), int(lib.GFO_MAX_FACETS)
    if facets > limit:
        raise InputError(f"friction: {facets} facets exceed the C core's GFO_MAX_FACETS = {limit}")


class FixedPointSolver:
    """A C core solver for one physical problem (``paraboloid`` or ``pyramid:K``).

    ``frac_bits`` must be the compiled format (``COMPILED_FRAC_BITS``; the bit-true model
    ``fixedpoint.model.BitTrueModel`` runs any other). ``network`` ('improved' or 'paper') sets the
    core up from the problem's data and design envelope alone (``fixedpoint.scaling.design_for_format``,
    no solver); None keeps the step rule tuned at the optimum ``u_star`` (the physical optimum as a
    state, from the reference solver when not given). ``tolerance`` (LSBs of the increment, see
    gfo_run) defaults to ``deadband``. The envelope setup's bounds are still loose, which costs
    resolution: see docs/float_model.md ("In fixed point, measured") before relying on it.
    ``momentum`` runs the core's momentum with restart on the dual integrators, with the
    constant-step momentum map's steps (docs/fixedpoint.md, "Momentum"); it needs ``network`` and
    the pyramid. ``network='dual'`` runs the core's dual map (GFO_PYRAMID_DUAL for the pyramid,
    GFO_PARABOLOID_DUAL for the paraboloid, with Q = d I and q = 0;
    ``fixedpoint.dual_setup.design_dual``, from the envelope alone), with or without ``momentum``.
    """

    def __init__(
        self,
        problem: GraspProblem,
        frac_bits: int = COMPILED_FRAC_BITS,
        u_star=None,
        tolerance: int | None = None,
        network: str | None = None,
        momentum: bool = False,
    ):
        _check_core_problem(problem)
        if not isinstance(momentum, bool):
            raise InputTypeError(f"momentum: expected True or False, got {momentum!r}")
        if tolerance is not None and (
            isinstance(tolerance, bool) or not isinstance(tolerance, (int, np.integer)) or tolerance < 0
        ):
            raise InputError(f"tolerance: expected an integer number of LSBs >= 0, got {tolerance!r}")
        check_compiled_format(frac_bits)
        self.setup: ScaledSetup | DualSetup
        self.fixed: FixedPointProblem | DualFixedProblem
        self.setup, self.fixed = prepare_setup(problem, frac_bits, u_star, network, momentum)
        self.core = CCore(self.fixed, self.setup.limits)
        self.tolerance = deadband(self.fixed) if tolerance is None else int(tolerance)
        self.set_wrench(problem.wrench)

    @property
    def problem(self) -> GraspProblem:
        return self.setup.physical

    @property
    def format(self):
        return self.fixed.format

    def set_wrench(self, wrench) -> None:
        """The physical external wrench f_ext (6,); refused if its scaled value is out of range."""
        scaled = self.setup.scaling.wrench(np.asarray(wrench, dtype=float).reshape(6))
        self.core.set_wrench(self.format.quantise(scaled, "wrench"))

    @property
    def forces(self) -> np.ndarray:
        """The current physical contact forces, (m, 3) in the contact frames."""
        return self.setup.scaling.forces(self.format.to_real(self.core.forces)).reshape(self.problem.m, 3)

    def run(self, max_steps: int = DEFAULT_MAX_STEPS) -> FixedPointResult:
        """Run from the current state (warm start) until converged or ``max_steps`` steps."""
        info = self.core.run(max_steps, self.tolerance)
        return FixedPointResult(
            info.status, info.message, info.steps, info.saturations, info.last_residual, self.forces, self.format.name
        )

    def solve(self, max_steps: int = DEFAULT_MAX_STEPS) -> FixedPointResult:
        """Cold start (state zero, wrench kept), then ``run``."""
        self.core.reset()
        return self.run(max_steps)
