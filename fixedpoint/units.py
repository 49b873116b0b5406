"""Integer-only conversions between a control loop's physical units and the core's Q-format, for
firmware without floating point: the generator of the C code and its exact Python twin.

The stated input format: a wrench as six int32, forces in ``force_lsb`` newtons and torques in
``torque_lsb`` newton-metres (micro-newtons and micro-newton-metres by default); the output
format: contact forces as int32 in ``force_lsb`` newtons. The core's wrench is a 6 x 6 matrix
times the physical one (diag(1, 1, 1, 1/L, 1/L, 1/L) / s for the uniform units of reference force
s and length L; the whitening L^-1 of the improved network, lower triangular) and each contact's
force is its unit s_i times the raw value 2^-F. Every term is a multiplication by a real
constant c (a matrix entry times its input LSB times 2^F; s_i 2^-F / force_lsb for a force), held
as c ~ M / 2^S with 2^30 <= M < 2^31 (31 significant bits) and applied with integers only:

    out = sign(v) * floor((|v| M + 2^(S-1)) / 2^S), then saturated to the output's range

(round half away from zero, on the magnitude, so that no negative number is shifted; |v| M is
below 2^62, exact in 64 bits). Each term is within one output LSB of the exact product (the
relative error of M is below 2^-30), a wrench row of k terms within k LSBs; terms below
NEGLIGIBLE (half an LSB for any int32 input) are left out. ``IntegerUnits.c_source`` writes the same arithmetic as C99.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from circuit.errors import InputError
from fixedpoint.qformat import Q_MAX, FormatError

INT32_MAX = 2**31 - 1
MAX_SHIFT = 62  # |v| M + 2^(S-1) stays below 2^63


@dataclass(frozen=True)
class Multiplier:
    """c ~ mult / 2^shift, 2^30 <= mult < 2^31 (or a smaller mult when shift hits 0 or MAX_SHIFT)."""

    mult: int
    shift: int

    @classmethod
    def of(cls, constant: float, name: str) -> Multiplier:
        if not (math.isfinite(constant) and constant > 0):
            raise FormatError(f"{name}: the conversion constant must be finite and > 0, got {constant!r}")
        shift = 30 - math.floor(math.log2(constant))
        shift = min(shift, MAX_SHIFT)
        if shift < 0:
            raise FormatError(
                f"{name}: the conversion constant {constant:.4g} is beyond 2^31 (an input LSB worth more "
                "than the whole range); choose a finer input unit"
            )
        mult = round(constant * 2.0**shift)
        if mult >= 2**31:  # rounding up reached 2^31: one bit less
            shift -= 1
            mult = round(constant * 2.0**shift)
        if mult == 0:
            raise FormatError(f"{name}: the conversion constant {constant:.4g} rounds to 0 (a far too fine unit)")
        return cls(int(mult), int(shift))

    @property
    def value(self) -> float:
        return self.mult / 2.0**self.shift

    def apply(self, values, limit: int) -> np.ndarray:
        """The integer conversion of int32 ``values``, saturated to [-limit, limit]."""
        v = np.asarray(values, dtype=np.int64)
        if np.any(np.abs(v) > 2**31):
            raise InputError("values: inputs must be 32-bit integers")
        half = (1 << self.shift) >> 1
        magnitude = (np.abs(v) * self.mult + half) >> self.shift
        return np.sign(v) * np.minimum(magnitude, limit)


# a wrench term smaller than this (times an int32 input, below half an LSB) is left out
NEGLIGIBLE = 2.0**-32
# a wrench term is held below this before its row is summed: six of them stay below 2^62, and a
# row far beyond the format's range (2^31) saturates as it should
TERM_LIMIT = 2**59


@dataclass(frozen=True)
class WrenchTerm:
    """One term of a core wrench row: sign * ``multiplier`` times the input's component ``column``."""

    row: int
    column: int
    sign: int
    multiplier: Multiplier


@dataclass(frozen=True)
class IntegerUnits:
    """The conversions of one scaled design: physical wrench (int32 in the input LSBs) -> the
    core's raw wrench, each row a sum of integer terms (one per component for the uniform units,
    a lower-triangular row of L^-1 for the improved network's whitening), each term held below
    TERM_LIMIT and the row's sum saturated to the format's range; and the core's raw forces -> int32 forces in
    ``force_lsb`` newtons, one multiplier per contact (or one for all)."""

    wrench: tuple[WrenchTerm, ...]
    force: tuple[Multiplier, ...]
    force_lsb: float
    torque_lsb: float

    @classmethod
    def for_matrix(
        cls, matrix, force_units, frac_bits: int, force_lsb: float = 1e-6, torque_lsb: float = 1e-6
    ) -> IntegerUnits:
        """The core's wrench = ``matrix`` (6 x 6) @ f_ext (N, N m), its forces = raw 2^-F times
        ``force_units`` (N, one per contact or one for all)."""
        one = 2.0**frac_bits
        lsb = np.array([force_lsb] * 3 + [torque_lsb] * 3)
        constants = np.asarray(matrix, dtype=float) * lsb * one
        terms = tuple(
            WrenchTerm(r, c, 1 if constants[r, c] > 0 else -1, Multiplier.of(abs(constants[r, c]), f"wrench[{r}]"))
            for r in range(6)
            for c in range(6)
            if abs(constants[r, c]) >= NEGLIGIBLE
        )
        force = tuple(Multiplier.of(float(u) / (one * force_lsb), "force") for u in np.ravel(force_units))
        return cls(terms, force, force_lsb, torque_lsb)

    @classmethod
    def for_scaling(
        cls, force_unit: float, length_unit: float, frac_bits: int, force_lsb: float = 1e-6, torque_lsb: float = 1e-6
    ) -> IntegerUnits:
        """The uniform units: f~ = D^-1 f / s, D = (1, 1, 1, L, L, L)."""
        matrix = np.diag([1.0] * 3 + [1.0 / length_unit] * 3) / force_unit
        return cls.for_matrix(matrix, [force_unit], frac_bits, force_lsb, torque_lsb)

    def wrench_to_core(self, wrench) -> np.ndarray:
        """int32 wrench (6,) or (k, 6) in the input LSBs -> the core's raw scaled wrench."""
        w = np.asarray(wrench, dtype=np.int64)
        out = np.zeros(w.shape, dtype=np.int64)
        for term in self.wrench:
            out[..., term.row] += term.sign * term.multiplier.apply(w[..., term.column], TERM_LIMIT)
        return np.clip(out, -Q_MAX, Q_MAX)

    def forces_from_core(self, raw) -> np.ndarray:
        """The core's raw forces (3m,) or (k, 3m) -> int32 forces in ``force_lsb`` newtons
        (saturated to int32); with one multiplier per contact, component j is contact j // 3's."""
        raw = np.asarray(raw, dtype=np.int64)
        if len(self.force) == 1:
            return self.force[0].apply(raw, INT32_MAX)
        if raw.shape[-1] != 3 * len(self.force):
            raise InputError(f"forces: expected {3 * len(self.force)} values (3 per contact), got {raw.shape[-1]}")
        columns = [self.force[j // 3].apply(raw[..., j], INT32_MAX) for j in range(raw.shape[-1])]
        return np.stack(columns, axis=-1)

    def c_source(self, prefix: str) -> str:
        """C99 functions ``{prefix}_wrench_to_core`` and ``{prefix}_forces_from_core`` (static inline,
        for a header included once: no warning where one is not used) doing exactly what ``wrench_to_core`` and ``forces_from_core`` do."""

        def table(kind: str, name: str, values) -> str:
            return f"static const {kind} {prefix}_{name}[{len(values)}] = {{{', '.join(map(str, values))}}};"

        t, f = self.wrench, self.force
        return f"""\
/* Integer-only unit conversions (fixedpoint.units): the wrench in int32 units of {self.force_lsb!r} N
 * (force) and {self.torque_lsb!r} N m (torque) into the core's scaled Q-format, and the core's
 * forces back into int32 units of {self.force_lsb!r} N. Each term is sign(v) floor((|v| M + 2^(S-1)) /
 * 2^S), held below 2^59; a wrench row sums its terms, saturated to the range; no floating point. */
{table("unsigned char", "wrench_row", [x.row for x in t])}
{table("unsigned char", "wrench_column", [x.column for x in t])}
{table("signed char", "wrench_sign", [x.sign for x in t])}
{table("int64_t", "wrench_mult", [x.multiplier.mult for x in t])}
{table("int", "wrench_shift", [x.multiplier.shift for x in t])}
{table("int64_t", "force_mult", [m.mult for m in f])}
{table("int", "force_shift", [m.shift for m in f])}

/* sign(v) * min(floor((|v| mult + 2^(shift-1)) / 2^shift), limit), exact: |v| mult < 2^62 */
static inline int64_t {prefix}_scale(int32_t v, int64_t mult, int shift, int64_t limit)
{{
    const uint64_t magnitude = v < 0 ? (uint64_t)-(int64_t)v : (uint64_t)v;
    const uint64_t half = ((uint64_t)1 << shift) >> 1;
    uint64_t out = (magnitude * (uint64_t)mult + half) >> shift;
    if (out > (uint64_t)limit) {{
        out = (uint64_t)limit;
    }}
    return v < 0 ? -(int64_t)out : (int64_t)out;
}}

static inline void {prefix}_wrench_to_core(const int32_t wrench[6], gfo_q out[6])
{{
    int64_t sum[6] = {{0, 0, 0, 0, 0, 0}}; /* at most 6 terms below 2^59 each */
    size_t k;
    int r;
    for (k = 0; k < sizeof {prefix}_wrench_row; ++k) {{
        const int64_t term = {prefix}_scale(wrench[{prefix}_wrench_column[k]], {prefix}_wrench_mult[k],
                                           {prefix}_wrench_shift[k], {TERM_LIMIT}LL);
        sum[{prefix}_wrench_row[k]] += {prefix}_wrench_sign[k] * term;
    }}
    for (r = 0; r < 6; ++r) {{
        out[r] = (gfo_q)(sum[r] > GFO_Q_MAX ? GFO_Q_MAX : sum[r] < -GFO_Q_MAX ? -GFO_Q_MAX : sum[r]);
    }}
}}

static inline void {prefix}_forces_from_core(const gfo_q *forces, int32_t *out, size_t length)
{{
    const size_t units = sizeof {prefix}_force_shift / sizeof {prefix}_force_shift[0];
    size_t i;
    for (i = 0; i < length && (units == 1 || i / 3 < units); ++i) {{ /* 3 components per contact */
        const size_t unit = units == 1 ? 0 : i / 3;
        out[i] = (int32_t){prefix}_scale(forces[i], {prefix}_force_mult[unit], {prefix}_force_shift[unit], INT32_MAX);
    }}
}}
"""
