"""The constants handed to the C core: a scaled problem and its steps as raw Q-format integers.

``FixedPointProblem`` holds the quantised constants of one scaled problem, as int64 numpy arrays of
raw values (value * 2^F), and derives from them the weights of the C ``gfo_problem`` struct
(gfo.h), the map folded into an affine iteration: ``weight_xx`` = I - hx Q, ``weight_xz`` = hx G',
``weight_zx`` = -hz G and ``step_mu`` = hx mu, each product of a step and a constant the exact
product of two raw values rounded once (half up) back to Q.F, the identity exact.
``check_range`` is the Python twin of the core's overflow check: for every 64-bit accumulation,
the magnitudes of its coefficients (a term that adds a 32-bit value times a constant counts the
constant; hx q and hz f_ext count hx and hz, z's own term 1) must sum to at most 2^31, so that no
signal values whatever can overflow an accumulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from circuit.discrete import DiscreteScheme
from circuit.errors import InputError
from circuit.friction import Paraboloid, Pyramid
from circuit.problem import GraspProblem
from fixedpoint.core_facts import ACC_LIMIT, PARABOLOID, PYRAMID
from fixedpoint.qformat import MIN_FRAC_BITS, Q_MAX, FormatError, QFormat, round_shift
from fixedpoint.scaling import ScaledSetup, design_for_format, optimum_state, scale_for_format

if TYPE_CHECKING:  # the dual map's setup builds on this module
    from fixedpoint.dual_model import DualFixedProblem
    from fixedpoint.dual_setup import DualSetup


@dataclass(frozen=True)
class FixedPointProblem:
    """Raw constants of one scaled problem (shapes: n = 3m, n_g = m K)."""

    frac_bits: int
    model: int  # PARABOLOID or PYRAMID
    facets: int  # 1 for the paraboloid
    Q: np.ndarray  # (n, n)
    q: np.ndarray  # (n,)
    G: np.ndarray  # (6, n)
    mu: np.ndarray  # (m,) paraboloid mu_i, or pyramid mu_i cos(pi/K)
    facet_cos: np.ndarray  # (K,) (empty for the paraboloid)
    facet_sin: np.ndarray  # (K,)
    step_x: np.ndarray  # (n,)
    step_y: np.ndarray  # (n_g,)
    step_z: np.ndarray  # (6,)
    momentum: bool = False  # gfo_problem.momentum: momentum with restart on the dual integrators (gfo.h)

    @property
    def m(self) -> int:
        return len(self.mu)

    @property
    def n_g(self) -> int:
        return self.m * self.facets

    @property
    def state_size(self) -> int:
        return 3 * self.m + self.n_g + 6

    @property
    def format(self) -> QFormat:
        return QFormat(self.frac_bits)

    def _fold(self, steps, values) -> np.ndarray:
        """steps * values (raw, broadcast) rounded half up to Q.F, as the core receives them."""
        return round_shift(np.asarray(steps, np.int64) * np.asarray(values, np.int64), self.frac_bits)

    @property
    def weight_xx(self) -> np.ndarray:
        """I - hx_i Q_ij, (n, n): x row i's weights on the old x, its own term included."""
        one = np.int64(1) << self.frac_bits
        return one * np.eye(3 * self.m, dtype=np.int64) - self._fold(self.step_x[:, None], self.Q)

    @property
    def weight_xz(self) -> np.ndarray:
        """hx_i G_ri, (n, 6): G' with row i scaled by x's step."""
        return self._fold(self.step_x[:, None], self.G.T)

    @property
    def weight_zx(self) -> np.ndarray:
        """-hz_r G_rj, (6, n)."""
        return -self._fold(self.step_z[:, None], self.G)

    @property
    def step_mu(self) -> np.ndarray:
        """hx_(3i+2) mu_i, (m,): the normal row's step times mu."""
        return self._fold(self.step_x[2::3], self.mu)

    @property
    def q_diagonal(self) -> bool:
        return bool(np.array_equal(self.Q, np.diag(np.diag(self.Q))))

    @classmethod
    def from_scaled(
        cls, problem: GraspProblem, scheme: DiscreteScheme, frac_bits: int, momentum: bool = False
    ) -> FixedPointProblem:
        """Quantise a scaled problem and its steps (round half up); refuse what does not fit.
        ``momentum`` sets the core's momentum (the steps must be a momentum map's: see
        ``prepare_from_envelope``)."""
        fmt = QFormat(frac_bits)
        model, facets, mu, angles = core_friction(problem)
        hx, hy, hz = scheme.per_integrator(problem)
        fixed = cls(
            fmt.frac_bits,
            model,
            facets,
            fmt.quantise(problem.Q, "Q"),
            fmt.quantise(problem.q, "q"),
            fmt.quantise(problem.G, "G"),
            fmt.quantise(mu, "mu"),
            fmt.quantise(np.cos(angles), "facet_cos"),
            fmt.quantise(np.sin(angles), "facet_sin"),
            fmt.quantise(hx, "step_x"),
            fmt.quantise(hy, "step_y"),
            fmt.quantise(hz, "step_z"),
            momentum,
        )
        if np.any(fixed.step_x <= 0) or np.any(fixed.step_y <= 0) or np.any(fixed.step_z <= 0):
            raise FormatError(f"steps: a step rounds to zero in {fmt.name}; use more fraction bits")
        check_range(fixed)
        return fixed


def core_friction(problem: GraspProblem):
    """The core's friction model for a problem: (gfo_model, facets K, the mu the core's g uses,
    the facet angles); refuses a model the core does not run."""
    friction = problem.friction
    if isinstance(friction, Paraboloid):
        return PARABOLOID, 1, problem.mu, np.zeros(0)
    if isinstance(friction, Pyramid):
        k = friction.facets
        return PYRAMID, k, problem.mu * np.cos(np.pi / k), 2 * np.pi * np.arange(k) / k
    raise FormatError(
        f"friction: the fixed-point core runs 'paraboloid' and 'pyramid:K', not "
        f"{friction.name!r} (see firmware_c/README.md for why not the cone)"
    )


def problem_arrays(p: FixedPointProblem) -> dict[str, np.ndarray]:
    """The arrays of the C gfo_problem struct, by field name, in the core's layout (weight_xx as
    its diagonal when Q is diagonal, as q_diagonal tells the core)."""
    weight_xx = p.weight_xx
    return {
        "weight_xx": np.diag(weight_xx) if p.q_diagonal else weight_xx,
        "q": p.q,
        "weight_xz": p.weight_xz,
        "weight_zx": p.weight_zx,
        "mu": p.mu,
        "step_mu": p.step_mu,
        "facet_cos": p.facet_cos,
        "facet_sin": p.facet_sin,
        "step_x": p.step_x,
        "step_y": p.step_y,
        "step_z": p.step_z,
    }


def coefficient_sums(p: FixedPointProblem) -> np.ndarray:
    """Per accumulation (x rows, z rows, paraboloid mu or pyramid facet rows), the raw
    coefficient magnitude sum that ``check_range`` holds to ACC_LIMIT."""
    n = 3 * p.m
    mu, step_x, step_mu = np.abs(p.mu), np.abs(p.step_x), np.abs(p.step_mu)
    x_rows = np.abs(p.weight_xx).sum(axis=1) + step_x + np.abs(p.weight_xz).sum(axis=1)
    # the tangential rows add hx times a rounded 2 x_t y or facet sum; the normal row hx mu y per facet
    x_rows = x_rows + np.where(np.arange(n) % 3 < 2, step_x, p.facets * np.repeat(step_mu, 3))
    if p.model == PARABOLOID:
        g_rows = 2 * mu  # the paraboloid's mu * x3 must stay below 2^61
    else:
        g_rows = np.concatenate(
            [
                np.ravel((np.abs(p.facet_cos) + np.abs(p.facet_sin))[None, :] + mu[:, None]),
                [np.abs(p.facet_cos).sum(), np.abs(p.facet_sin).sum()],
            ]
        )
    z_rows = (1 << p.frac_bits) + np.abs(p.weight_zx).sum(axis=1) + np.abs(p.step_z)
    # the momentum's d + beta (d - d_prev), beta < 1: coefficients 1 + beta and beta, below 3 (the
    # restart test's sum is bounded by its clip, gfo.h, whatever the constants)
    extrapolation = [3 << p.frac_bits] if p.momentum else []
    return np.concatenate([x_rows, z_rows, np.ravel(g_rows), extrapolation])


def check_range(p: FixedPointProblem) -> None:
    """Refuse constants whose accumulations could overflow 64 bits, naming a format that fits."""
    for name in ("weight_xx", "weight_xz", "weight_zx", "step_mu"):
        if np.any(np.abs(getattr(p, name)) > Q_MAX):
            raise FormatError(
                f"constants: {name} (built from a step times a constant) exceeds the 32-bit range of "
                f"{p.format.name}; use fewer fraction bits or smaller steps"
            )
    sums = coefficient_sums(p)
    worst = float(sums.max())
    if worst <= ACC_LIMIT:
        return
    # the sums scale as 2^F: the format with `bits` fraction bits fits when worst * 2^(bits - F) <= 2^31
    bits = p.frac_bits
    while bits >= MIN_FRAC_BITS and worst * 2.0 ** (bits - p.frac_bits) > ACC_LIMIT:
        bits -= 1
    real = worst * 2.0**-p.frac_bits
    hint = (
        f"; {QFormat(bits).name} (frac_bits <= {bits}) would fit"
        if bits >= MIN_FRAC_BITS
        else "; no 32-bit format fits it"
    )
    raise FormatError(
        f"constants: an accumulation's coefficients sum to {real:.4g}, beyond the "
        f"{2.0 ** (31 - p.frac_bits):.4g} that {p.format.name} can "
        f"accumulate without overflow{hint}"
    )


def check_supported(physical: GraspProblem, frac_bits: int) -> None:
    """Refuse at once what no scaling can fix: a format outside 8..29, a friction model the core
    does not run, a pyramid's mu cos(pi/K) beyond the format's range (no force unit changes it)."""
    fmt = QFormat(frac_bits)
    model, _, mu, _ = core_friction(physical)
    if model == PYRAMID:
        fmt.quantise(mu, "mu")


def prepare(physical: GraspProblem, frac_bits: int, u_star=None) -> tuple[ScaledSetup, FixedPointProblem]:
    """Scale a physical problem for the format and quantise its constants. If it does not fit,
    the FormatError says which smaller number of fraction bits the whole problem does fit (found
    by preparing it again with fewer bits)."""
    check_supported(physical, frac_bits)
    if u_star is None:
        u_star = optimum_state(physical)
    try:
        setup = scale_for_format(physical, frac_bits, u_star)
        return setup, FixedPointProblem.from_scaled(setup.problem, setup.scheme, frac_bits)
    except FormatError as err:
        for bits in range(frac_bits - 1, MIN_FRAC_BITS - 1, -1):
            try:
                setup = scale_for_format(physical, bits, u_star)
                FixedPointProblem.from_scaled(setup.problem, setup.scheme, bits)
            except FormatError:
                continue
            raise FormatError(f"{err}; the whole problem fits {QFormat(bits).name} (frac_bits={bits})") from None
        raise FormatError(
            f"{err}; the whole problem fits no 32-bit format with at least {MIN_FRAC_BITS} fraction bits"
        ) from None


def prepare_from_envelope(
    physical: GraspProblem, frac_bits: int, network: str = "improved", momentum: bool = False
) -> tuple[ScaledSetup, FixedPointProblem]:
    """As ``prepare``, from the problem's data and design envelope alone (no solver): the network
    ``network`` made for the format by ``fixedpoint.scaling.design_for_format``, rails and envelope
    test in ``setup.limits``; ``momentum``: the core's momentum with the constant-step momentum
    map's steps (the pyramid only)."""
    check_supported(physical, frac_bits)
    setup = design_for_format(physical, frac_bits, network, momentum)
    return setup, FixedPointProblem.from_scaled(setup.problem, setup.scheme, frac_bits, momentum)


def prepare_setup(
    physical: GraspProblem, frac_bits: int, u_star=None, network: str | None = None, momentum: bool = False
) -> tuple[ScaledSetup | DualSetup, FixedPointProblem | DualFixedProblem]:
    """The core's setup: ``prepare`` (scaled and stepped at the optimum, ``u_star`` or the
    reference solver's) when ``network`` is None, the dual map's ``design_dual`` for 'dual', else
    ``prepare_from_envelope``; the core's momentum needs a network set up from the envelope."""
    from fixedpoint.dual_setup import design_dual  # it builds on this module (see the imports)

    if momentum and network is None:
        raise InputError("momentum: the core's momentum needs a network set up from the envelope (network=...)")
    if network is None:
        return prepare(physical, frac_bits, u_star)
    if network == "dual":
        dual = design_dual(physical, frac_bits, momentum)
        return dual, dual.fixed
    return prepare_from_envelope(physical, frac_bits, network, momentum)
