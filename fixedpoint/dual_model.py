"""The C core's dual maps (GFO_PYRAMID_DUAL and GFO_PARABOLOID_DUAL, gfo.h "The dual map") in
Python: their raw constants (``DualFixedProblem``, from a ``circuit.dual_network.DualNetwork``) and
their bit-true model (``DualBitTrueModel``), identical to firmware_c/src/gfo.c bit for bit after
every step.

    v = [G~' z^],  x_i = P_i(v_i),  z+ = [z^ - G~ x - L^-1 f_ext]

P_i is gfo_project's integer branch rule for the pyramid, gfo_project_paraboloid's fixed search for
the paraboloid (``paraboloid_projection``; gfo.h, "The paraboloid's dual map").

The state is (x, z): there are no multipliers, so the batch's y has no columns and the momentum,
the rails, the envelope and gfo_run's convergence test are the primal model's (``BitTrueModel``);
a change is the larger of the gradient z+ - z^ and the step z+ - z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from circuit.dual_network import DualNetwork
from circuit.errors import InputError
from circuit.friction import Paraboloid, Pyramid
from circuit.problem import GraspProblem, ProblemError
from fixedpoint.core_facts import ACC_LIMIT, PARABOLOID_DUAL, PARABOLOID_SCALES, PYRAMID_DUAL
from fixedpoint.envelope_units import NO_LIMITS, CoreLimits
from fixedpoint.model import BitTrueModel
from fixedpoint.qformat import MIN_FRAC_BITS, Q_MAX, FormatError, QFormat, round_shift, saturate


def dual_facets(problem: GraspProblem) -> int:
    """K of the problem's pyramid, 0 for the paraboloid (the core's two dual maps); ProblemError
    for another friction model."""
    if isinstance(problem.friction, Paraboloid):
        return 0
    if not isinstance(problem.friction, Pyramid):
        raise ProblemError(
            f"friction: the core's dual map runs the pyramid and the paraboloid, not {problem.friction.name}"
        )
    return problem.friction.facets


def _none() -> np.ndarray:
    return np.zeros(0, np.int64)


@dataclass(frozen=True)
class DualFixedProblem:
    """Raw constants of a dual map for one scaled grasp (n = 3m): the pyramid's (facets = K) or the
    paraboloid's (facets = 0: mu holds its mu_i, the pyramid's arrays are empty)."""

    frac_bits: int
    facets: int
    weight: np.ndarray  # G~ (6, n): the core's weight_xz is its transpose, weight_zx its negative
    whiten: np.ndarray  # L^-1 (6, 6)
    mu: np.ndarray  # (m,) the pyramid's c_i = mu_i cos(pi/K), the paraboloid's mu_i (scaled)
    edge_mu: np.ndarray = field(default_factory=_none)  # (m,) mu_i
    facet_gain: np.ndarray = field(default_factory=_none)  # (m,) 1 / (1 + c_i^2)
    edge_gain: np.ndarray = field(default_factory=_none)  # (m,) 1 / (1 + mu_i^2)
    facet_cos: np.ndarray = field(default_factory=_none)  # (K,) cos(2 pi j / K)
    facet_sin: np.ndarray = field(default_factory=_none)
    edge_cos: np.ndarray = field(default_factory=_none)  # (K,) cos((2j + 1) pi / K)
    edge_sin: np.ndarray = field(default_factory=_none)
    momentum: bool = False

    q_diagonal = False
    n_g = 0  # no multipliers

    @property
    def model(self) -> int:
        return PYRAMID_DUAL if self.facets else PARABOLOID_DUAL

    @property
    def m(self) -> int:
        return len(self.mu)

    @property
    def state_size(self) -> int:
        return 3 * self.m + 6

    @property
    def format(self) -> QFormat:
        return QFormat(self.frac_bits)

    @classmethod
    def from_network(cls, net: DualNetwork, frac_bits: int, momentum: bool = False) -> DualFixedProblem:
        """Quantise a dual network's weights (round half up); FormatError naming the field that does
        not fit, or an accumulation that could overflow (``check_dual_range``)."""
        if net.scale != 1.0:
            raise FormatError("problem: the core's dual map runs Q = I (scale the objective first)")
        fmt = QFormat(frac_bits)
        k = dual_facets(net.problem)
        mu = np.asarray(net.problem.mu, dtype=float)
        if k == 0:
            weight, whiten = fmt.quantise(net.weight, "weight"), fmt.quantise(net.whiten, "whiten")
            fixed = cls(fmt.frac_bits, 0, weight, whiten, fmt.quantise(net.mu, "mu"), momentum=momentum)
            check_dual_range(fixed)
            check_paraboloid_resolution(fixed)
            return fixed
        c = mu * np.cos(np.pi / k)
        facet, edge = 2 * np.pi * np.arange(k) / k, (2 * np.arange(k) + 1) * np.pi / k
        fixed = cls(
            fmt.frac_bits,
            k,
            fmt.quantise(net.weight, "weight"),
            fmt.quantise(net.whiten, "whiten"),
            fmt.quantise(c, "mu"),
            fmt.quantise(mu, "edge_mu"),
            fmt.quantise(1 / (1 + c * c), "facet_gain"),
            fmt.quantise(1 / (1 + mu * mu), "edge_gain"),
            fmt.quantise(np.cos(facet), "facet_cos"),
            fmt.quantise(np.sin(facet), "facet_sin"),
            fmt.quantise(np.cos(edge), "edge_cos"),
            fmt.quantise(np.sin(edge), "edge_sin"),
            momentum,
        )
        check_dual_range(fixed)
        return fixed

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays of the C gfo_problem struct the dual map reads, by field name."""
        shared = {"weight_xz": self.weight.T, "weight_zx": -self.weight, "whiten": self.whiten, "mu": self.mu}
        if not self.facets:
            return shared
        return {
            **shared,
            "edge_mu": self.edge_mu,
            "facet_gain": self.facet_gain,
            "edge_gain": self.edge_gain,
            "facet_cos": self.facet_cos,
            "facet_sin": self.facet_sin,
            "edge_cos": self.edge_cos,
            "edge_sin": self.edge_sin,
        }


def dual_coefficient_sums(p: DualFixedProblem) -> dict[str, float]:
    """Per kind of accumulation, the largest raw coefficient magnitude sum gfo_check_dual holds to
    ACC_LIMIT: the v rows, the facets' and edges' dot products, the z rows (z, -G~ x and L^-1 f_ext)."""
    sums = {
        "weight (a v row)": float(np.abs(p.weight).sum(axis=0).max()),
        "weight, whiten (a z row)": float(
            ((1 << p.frac_bits) + np.abs(p.weight).sum(axis=1) + np.abs(p.whiten).sum(axis=1)).max()
        ),
    }
    if p.facets:
        facets = np.abs(p.facet_cos) + np.abs(p.facet_sin)
        sums["mu (a facet's d_j - c v3)"] = float(facets.max() + np.abs(p.mu).max())
        sums["edge_cos, edge_sin (an edge's dot product)"] = float((np.abs(p.edge_cos) + np.abs(p.edge_sin)).max())
    return sums


def check_dual_range(p: DualFixedProblem) -> None:
    """The Python twin of gfo_check_dual's range and friction checks, the field named."""
    one = 1 << p.frac_bits
    ranges = (("mu", 0, Q_MAX), ("edge_mu", 0, Q_MAX), ("facet_gain", 1, one), ("edge_gain", 1, one))
    for name, low, high in ranges if p.facets else (("mu", 1, Q_MAX),):  # the paraboloid divides by mu
        values = getattr(p, name)
        if values.min() < low or values.max() > high:
            raise FormatError(f"{name}: raw values must lie in {low} .. {high} in {p.format.name}")
    for name, total in dual_coefficient_sums(p).items():
        if total > ACC_LIMIT:
            # the sums scale as 2^F: F - ceil(log2(total / 2^31)) fraction bits would hold them
            bits = p.frac_bits - math.ceil(math.log2(total / ACC_LIMIT))
            hint = f"; {QFormat(bits).name} (frac_bits <= {bits}) would fit" if bits >= MIN_FRAC_BITS else ""
            raise FormatError(
                f"{name}: the coefficients sum to {total * 2.0**-p.frac_bits:.4g}, beyond the "
                f"{2.0 ** (31 - p.frac_bits):.4g} that {p.format.name} can accumulate without overflow{hint}"
            )


GAIN_BITS = 30  # the paraboloid's gain g = gain 2^-(30 + e), gain in [2^29, 2^30]


def _toward_zero(a: np.ndarray, k) -> np.ndarray:
    """a / 2^k rounded toward zero (gfo_toward_zero)."""
    return np.where(a < 0, -((-a) >> k), a >> k)


def _beyond_root(r, slope, mu, gain, e) -> np.ndarray:
    """gfo_beyond_root elementwise: the cubic 2 R g^3 + (mu - 2 s) g - mu >= 0 at
    g = gain 2^-(30 + e), in the core's integers (exact, no overflow: gfo.c)."""
    g3 = (((gain * gain) >> GAIN_BITS) * gain) >> GAIN_BITS
    need = (mu << GAIN_BITS) - _toward_zero(slope * gain, e)
    high = (r >> 31) * g3
    cubic = (np.minimum(high, (1 << 31) - 1) << 31) + (r & 0x7FFFFFFF) * g3
    held = np.where(e == 0, cubic >= (need + 1) >> 1, (cubic >> np.maximum(e - 1, 0)) >= need)
    return (need <= 0) | (high >= 1 << 31) | held


def _gain(r, slope, mu, outside) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """gfo_project_paraboloid's search: the scale e (the largest, up to PARABOLOID_SCALES, with the
    test true at g = 2^-e), then 29 halvings of the gain in [2^29, 2^30]; (hi, e, R >> 2e)."""
    e = np.zeros_like(r)
    one = np.full_like(r, 1 << GAIN_BITS)
    rising = outside.copy()
    for _ in range(PARABOLOID_SCALES):
        rising &= _beyond_root(r >> (2 * e + 2), slope, mu, one, e + 1)
        e += rising
    r = r >> (2 * e)
    lo, hi = one >> 1, one
    for _ in range(GAIN_BITS - 1):
        mid = (lo + hi) >> 1
        beyond = _beyond_root(r, slope, mu, mid, e)
        hi, lo = np.where(beyond, mid, hi), np.where(beyond, lo, mid)
    return hi, e, r


def paraboloid_projection(v: np.ndarray, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """gfo_project_paraboloid for raw v (..., 3) and raw mu (...,) >= 1: the raw x and where its n
    was clipped at the range. Inside (|w|^2 <= mu s) v is kept; outside, R = floor(|w|^2 / mu), the
    gain g = hi 2^-(30 + e) (``_gain``) and x = ([g w], [R g^2]) (gfo.h)."""
    v = np.asarray(v, dtype=np.int64)
    mu = np.broadcast_to(np.asarray(mu, dtype=np.int64), v.shape[:-1])
    squares = v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1]
    outside = squares > mu * v[..., 2]
    hi, e, r = _gain(squares // np.where(outside, mu, 1), mu - 2 * v[..., 2], mu, outside)
    shift = (GAIN_BITS + e)[..., None]
    size = (np.abs(v[..., :2]) * hi[..., None] + (np.int64(1) << (shift - 1))) >> shift
    t = np.where(v[..., :2] < 0, -size, size)
    g2 = (hi * hi) >> GAIN_BITS
    high = (r >> 31) * g2
    low = ((r & 0x7FFFFFFF) * g2 + (1 << (GAIN_BITS - 1))) >> GAIN_BITS
    normal = np.where(high < 1 << 31, (np.minimum(high, 1 << 31) << 1) + low, Q_MAX + 1)
    clipped = outside & (normal > Q_MAX)
    x = np.concatenate([t, np.minimum(normal, Q_MAX)[..., None]], axis=-1)
    return np.where(outside[..., None], x, v), clipped


# the paraboloid's mu_i / unit is its one constant whose raw value sets a relative error (the
# pyramid's mu is a pure number): below this many LSBs its rounding alone moves the friction limit
# by more than 1/128 (measured: real grasps whose mu holds 14 .. 150 LSBs settle 1.6e-3 .. 4e-3 off)
MIN_MU_LSBS = 64


def check_paraboloid_resolution(p: DualFixedProblem) -> None:
    """FormatError naming mu when a paraboloid's raw mu_i is below MIN_MU_LSBS."""
    low = int(p.mu.min())
    if low < MIN_MU_LSBS:
        raise FormatError(
            f"mu: the paraboloid's mu_i / force unit is {low} LSBs in {p.format.name}, below the "
            f"{MIN_MU_LSBS} whose rounding keeps it within 1/128 (the envelope's bound on |z| sets the "
            "force unit: a smaller envelope gives a finer one)"
        )


def _take(table: np.ndarray, index: np.ndarray) -> np.ndarray:
    """table[b, index[b, ...]] per batch row: a per-problem constant at an index per contact."""
    return np.take_along_axis(table, index.reshape(index.shape[0], -1), axis=1).reshape(index.shape)


class DualBitTrueModel(BitTrueModel):
    """A batch of dual-map solvers of one shape (m, K), one format and one momentum setting; the
    state (x, z) as int64 arrays of raw values (y has no columns)."""

    def __init__(self, problems, limits: CoreLimits | list[CoreLimits] = NO_LIMITS):
        problems = [problems] if isinstance(problems, DualFixedProblem) else list(problems)
        if not problems or not all(isinstance(p, DualFixedProblem) for p in problems):
            raise InputError("problems: at least one DualFixedProblem is needed, and only those")
        first = problems[0]
        for i, p in enumerate(problems):
            if (p.m, p.facets, p.frac_bits, p.momentum) != (first.m, first.facets, first.frac_bits, first.momentum):
                raise InputError(f"problems[{i}]: a batch needs one shape (m, K), one format and one momentum")
        self.problems = problems
        self.frac_bits, self.model, self.m, self.facets = first.frac_bits, first.model, first.m, first.facets
        self.momentum = first.momentum
        for name in DualFixedProblem.__dataclass_fields__:
            if name not in ("frac_bits", "facets", "momentum"):
                setattr(self, name, np.stack([getattr(p, name) for p in problems]).astype(np.int64))
        self._start_state(limits, 0)

    def _narrow_where(self, acc, taken, clips):
        """[acc] where the core computes it (``taken``), its clips counted there only."""
        rounded = round_shift(acc, self.frac_bits)
        clips += (taken & (np.abs(rounded) > Q_MAX)).reshape(self.batch, -1).sum(axis=1)
        return saturate(rounded)

    def _project(self, v, clips):
        """The projection of every contact of the batch: v (B, m, 3) raw -> x (B, m, 3)."""
        if not self.facets:
            x, clipped = paraboloid_projection(v, self.mu)
            clips += clipped.reshape(self.batch, -1).sum(axis=1)
            return x
        return self._project_pyramid(v, clips)

    def _project_pyramid(self, v, clips):
        """gfo_project for every contact of the batch: v (B, m, 3) raw -> x (B, m, 3)."""
        k, one = self.facets, np.int64(1) << self.frac_bits
        cos, sin, c = self.facet_cos[:, None, :], self.facet_sin[:, None, :], self.mu
        d = cos * v[..., :1] + sin * v[..., 1:2]  # (B, m, K), exact
        j = np.argmax(d, axis=2)  # the first on a tie, as the core's strict comparison

        def at(index):
            return np.take_along_axis(d, index[..., None], axis=2)[..., 0]

        excess = at(j) - c * v[..., 2]
        outside = excess > 0
        nxt, prv = (j + 1) % k, (j - 1) % k
        side = np.where(at(nxt) >= at(prv), nxt, prv)
        scaled = self._narrow_where(excess, outside, clips)
        scaled = self._narrow_where(scaled * self.facet_gain, outside, clips)
        normal = np.stack([_take(self.facet_cos, j), _take(self.facet_sin, j), -np.broadcast_to(c, j.shape)], axis=2)
        plane = self._narrow_where(v * one - scaled[..., None] * normal, outside[..., None], clips)
        held = (
            _take(self.facet_cos, side) * plane[..., 0]
            + _take(self.facet_sin, side) * plane[..., 1]
            - c * plane[..., 2]
            <= 0
        )
        on_edge = outside & ~held
        edge = np.where(side == nxt, j, prv)
        e_cos, e_sin, mu = _take(self.edge_cos, edge), _take(self.edge_sin, edge), self.edge_mu
        lean = self._narrow_where(e_cos * v[..., 0] + e_sin * v[..., 1], on_edge, clips)
        along = self._narrow_where(mu * lean + v[..., 2] * one, on_edge, clips)
        along = np.where(along > 0, self._narrow_where(along * self.edge_gain, on_edge & (along > 0), clips), 0)
        slope = self._narrow_where(along * mu, on_edge, clips)
        ray = np.stack(
            [
                self._narrow_where(slope * e_cos, on_edge, clips),
                self._narrow_where(slope * e_sin, on_edge, clips),
                along,
            ],
            axis=2,
        )
        return np.where(outside[..., None], np.where(held[..., None], plane, ray), v)

    def step(self):
        """One step of the dual map for every problem (gfo_momentum_start, gfo_dual_step,
        gfo_momentum_end); returns (saturations, clamps, largest change) per problem, a change the
        larger of |z+ - z^| and |z+ - z|."""
        clips = np.zeros(self.batch, np.int64)
        clamps = np.zeros(self.batch, np.int64)
        before, z = self.z, self.z
        if self.momentum:
            _, z, k = self._extrapolate(clips, clamps)
        v = self._narrow(np.einsum("brn,br->bn", self.weight, z), clips).reshape(self.batch, self.m, 3)
        x = self._project(v, clips).reshape(self.batch, -1)
        acc = (
            (z << self.frac_bits)
            - np.einsum("brn,bn->br", self.weight, x)
            - np.einsum("brc,bc->br", self.whiten, self.wrench)
        )
        z_new = self._narrow(acc, clips)
        clamps += np.sum(np.abs(z_new) > self.rail_z, axis=1)
        z_new = np.clip(z_new, -self.rail_z, self.rail_z)
        if self.momentum:
            self._restart(z_new, z, before, k)
        self.x, self.z = x, z_new
        # the gradient z+ - z^ and the step z+ - z (the same without momentum)
        change = np.maximum(np.abs(z_new - z), np.abs(z_new - before))
        return clips, clamps, np.max(change, axis=1)
