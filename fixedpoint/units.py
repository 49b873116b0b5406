"""Integer-only conversions between a control loop's physical units and the core's Q-format, for
firmware without floating point: the generator of the C code and its exact Python twin.

The stated input format: a wrench as six int32, forces in ``force_lsb`` newtons and torques in
``torque_lsb`` newton-metres (micro-newtons and micro-newton-metres by default); the output
format: contact forces as int32 in ``force_lsb`` newtons. Each conversion is a multiplication by
a real constant c (for a wrench component r: 2^F / (s D_r) times its input LSB, D = (1, 1, 1, L,
L, L) for the scaling's reference force s and length L; for a force: s 2^-F / force_lsb), held
as c ~ M / 2^S with 2^30 <= M < 2^31 (31 significant bits) and applied with integers only:

    out = sign(v) * floor((|v| M + 2^(S-1)) / 2^S), then saturated to the output's range

(round half away from zero, on the magnitude, so that no negative number is shifted; |v| M is
below 2^62, exact in 64 bits). The result is within one output LSB of the exact product (the
relative error of M is below 2^-30). ``IntegerUnits.c_source`` writes the same arithmetic as C99.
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


@dataclass(frozen=True)
class IntegerUnits:
    """The conversions of one scaled design: physical wrench (int32 in the input LSBs) -> the
    core's raw wrench, and the core's raw forces -> int32 forces in ``force_lsb`` newtons."""

    wrench: tuple[Multiplier, ...]  # 6, per component
    force: Multiplier
    force_lsb: float
    torque_lsb: float

    @classmethod
    def for_scaling(
        cls, force_unit: float, length_unit: float, frac_bits: int, force_lsb: float = 1e-6, torque_lsb: float = 1e-6
    ) -> IntegerUnits:
        one = 2.0**frac_bits
        rows = [force_lsb / force_unit] * 3 + [torque_lsb / (force_unit * length_unit)] * 3
        wrench = tuple(Multiplier.of(r * one, f"wrench[{i}]") for i, r in enumerate(rows))
        return cls(wrench, Multiplier.of(force_unit / (one * force_lsb), "force"), force_lsb, torque_lsb)

    def wrench_to_core(self, wrench) -> np.ndarray:
        """int32 wrench (6,) or (k, 6) in the input LSBs -> the core's raw scaled wrench."""
        w = np.asarray(wrench, dtype=np.int64)
        return np.stack([m.apply(w[..., r], Q_MAX) for r, m in enumerate(self.wrench)], axis=-1)

    def forces_from_core(self, raw) -> np.ndarray:
        """The core's raw forces -> int32 forces in ``force_lsb`` newtons (saturated to int32)."""
        return self.force.apply(raw, INT32_MAX)

    def c_source(self, prefix: str) -> str:
        """C99 functions ``{prefix}_wrench_to_core`` and ``{prefix}_forces_from_core`` (static, for
        a header included once) doing exactly what ``wrench_to_core`` and ``forces_from_core`` do."""
        mults = ", ".join(f"{m.mult}" for m in self.wrench)
        shifts = ", ".join(f"{m.shift}" for m in self.wrench)
        return f"""\
/* Integer-only unit conversions (fixedpoint.units): the wrench in int32 units of {self.force_lsb!r} N
 * (force) and {self.torque_lsb!r} N m (torque) into the core's scaled Q-format, and the core's
 * forces back into int32 units of {self.force_lsb!r} N. out = sign(v) floor((|v| M + 2^(S-1)) / 2^S),
 * saturated; no floating point. */
static const int64_t {prefix}_wrench_mult[6] = {{{mults}}};
static const int {prefix}_wrench_shift[6] = {{{shifts}}};

/* sign(v) * min(floor((|v| mult + 2^(shift-1)) / 2^shift), limit), exact: |v| mult < 2^62 */
static int64_t {prefix}_scale(int32_t v, int64_t mult, int shift, int64_t limit)
{{
    const uint64_t magnitude = v < 0 ? (uint64_t)-(int64_t)v : (uint64_t)v;
    const uint64_t half = ((uint64_t)1 << shift) >> 1;
    uint64_t out = (magnitude * (uint64_t)mult + half) >> shift;
    if (out > (uint64_t)limit) {{
        out = (uint64_t)limit;
    }}
    return v < 0 ? -(int64_t)out : (int64_t)out;
}}

static void {prefix}_wrench_to_core(const int32_t wrench[6], gfo_q out[6])
{{
    int r;
    for (r = 0; r < 6; ++r) {{
        out[r] = (gfo_q){prefix}_scale(wrench[r], {prefix}_wrench_mult[r], {prefix}_wrench_shift[r], GFO_Q_MAX);
    }}
}}

static void {prefix}_forces_from_core(const gfo_q *forces, int32_t *out, size_t length)
{{
    size_t i;
    for (i = 0; i < length; ++i) {{
        out[i] = (int32_t){prefix}_scale(forces[i], {self.force.mult}, {self.force.shift}, INT32_MAX);
    }}
}}
"""
