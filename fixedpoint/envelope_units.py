"""The core's rails and load envelope in its own units: what gfo_problem's ``rail_y``, ``rail_z``
and ``envelope`` hold (``fixedpoint.codegen.c_problem`` writes them into the problem's C text).

Rails (gfo.h, "Rails (anti-windup)"): each step holds every multiplier y_j in [0, rail_y[j]] and
every z_r in [-rail_z[r], rail_z[r]], so a load the forces cannot balance cannot wind the dual
integrators up past them, and the core comes back by itself when the load does. The envelope
(circuit.envelope.LoadEnvelope: |force| <= max_force N, |torque| <= max_torque N m) enters as
the two bounds the core compares the scaled wrench with in gfo_set_wrench: max_force / s and
max_torque / (s L) for the scaling's reference force s and length L, rounded up to the format,
so that every physical wrench inside the envelope is inside for the core too (up to the
wrench's own rounding, half an LSB per component).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from circuit.envelope import LoadEnvelope
from circuit.errors import InputError, InputTypeError
from fixedpoint.qformat import Q_MAX, FormatError, QFormat


@dataclass(frozen=True)
class CoreLimits:
    """Raw rails and envelope of one problem (int64 arrays; None: the field is NULL)."""

    rail_y: np.ndarray | None = None  # (n_g,), each in 1 .. Q_MAX
    rail_z: np.ndarray | None = None  # (6,)
    envelope: np.ndarray | None = None  # (2,): largest |force| and |torque|, scaled, raw

    def __post_init__(self):
        if (self.rail_y is None) != (self.rail_z is None):
            raise InputError("rails: rail_y and rail_z are given together or not at all")
        for name in ("rail_y", "rail_z", "envelope"):
            value = getattr(self, name)
            if value is None:
                continue
            raw = np.asarray(value, dtype=np.int64).ravel()
            low = 0 if name == "envelope" else 1
            if raw.size and (raw.min() < low or raw.max() > Q_MAX):
                raise InputError(f"{name}: raw values must be in {low} .. {Q_MAX}")
            object.__setattr__(self, name, raw)
        if self.rail_z is not None and self.rail_z.size != 6:
            raise InputError(f"rail_z: expected 6 values, got {self.rail_z.size}")
        if self.envelope is not None and self.envelope.size != 2:
            raise InputError(f"envelope: expected 2 values (force, torque), got {self.envelope.size}")

    def rails(self, n_g: int) -> tuple[np.ndarray, np.ndarray]:
        """(rail_y, rail_z) as the core holds them: the format's range where the fields are NULL."""
        if self.rail_y is None or self.rail_z is None:
            return np.full(n_g, Q_MAX, dtype=np.int64), np.full(6, Q_MAX, dtype=np.int64)
        return self.rail_y, self.rail_z

    def arrays(self) -> dict[str, np.ndarray]:
        """The given fields by gfo_problem field name (NULL ones left out, and an empty rail_y: the
        dual map has no multipliers, and its rail_y is NULL)."""
        fields = {name: getattr(self, name) for name in ("rail_y", "rail_z", "envelope")}
        return {name: value for name, value in fields.items() if value is not None and value.size}


NO_LIMITS = CoreLimits()


def envelope_bounds(envelope: LoadEnvelope, force_unit: float, length_unit: float, fmt: QFormat) -> np.ndarray:
    """The core's envelope (raw) for the uniform units: max_force / s and max_torque / (s L)."""
    return raw_envelope((envelope.max_force / force_unit, envelope.max_torque / (force_unit * length_unit)), fmt)


# The core sees a load rounded to the nearest LSB in each of its three force (or torque) entries,
# which moves the part's length by up to sqrt(3) / 2 LSB: the envelope is widened by that much.
WRENCH_ROUNDING_LSB = math.sqrt(3) / 2


def raw_envelope(scaled, fmt: QFormat) -> np.ndarray:
    """The core's envelope (raw) from the largest scaled |force| and |torque| of its input, widened
    by the rounding of the load's entries and rounded up, so that every load inside stays inside;
    FormatError beyond the format's range."""
    raw = np.array([math.ceil(v * fmt.one + WRENCH_ROUNDING_LSB) for v in scaled], dtype=np.int64)
    if raw.max() > Q_MAX:
        raise FormatError(
            f"envelope: the scaled bounds {scaled[0]:.4g}, {scaled[1]:.4g} exceed the range of {fmt.name} "
            f"({fmt.range:.4g})"
        )
    return raw


def rails_from_bounds(y_bound, z_bound, fmt: QFormat, n_g: int) -> tuple[np.ndarray, np.ndarray]:
    """Raw rails from real bounds (scalars or per-signal arrays) of the multipliers y and of z,
    rounded up and kept within the format's range."""

    def raw(bound, size: int) -> np.ndarray:
        values = np.broadcast_to(np.asarray(bound, dtype=float), (size,))
        if np.any(~np.isfinite(values)) or np.any(values <= 0):
            raise InputError("rails: bounds must be finite and > 0")
        return np.minimum(np.ceil(values * fmt.one), Q_MAX).astype(np.int64)

    return raw(y_bound, n_g), raw(z_bound, 6)


def check_raw_state(u, n_x: int, rail_y: np.ndarray, rail_z: np.ndarray) -> np.ndarray:
    """A raw state u = (x, y, z) (..., n_x + n_g + 6) checked as gfo_set_state checks it, with the
    field named: integers only (no silent rounding of fractions, complex or text), every value
    within +-Q_MAX (-2^31 has no positive twin), multipliers y >= 0 and y, z within their rails."""
    try:
        values = np.asarray(u)
    except ValueError:  # a ragged nesting of lists
        raise InputError("state: expected an array of raw values of one shape") from None
    if values.dtype.kind not in "iu" and not (values.dtype.kind == "f" and np.all(np.isfinite(values))):
        raise InputTypeError(f"state: expected raw integer values, got {values.dtype} values")
    if values.dtype.kind == "f" and np.any(values != np.round(values)):
        raise InputTypeError("state: raw values are integers (a fraction would be dropped)")
    n_g = rail_y.shape[-1]
    if values.shape[-1:] != (n_x + n_g + 6,):
        raise InputError(f"state: expected {n_x + n_g + 6} values (x, y, z), got shape {values.shape}")
    if np.any(np.abs(values) > Q_MAX):
        raise InputError(f"state: raw values must be within +-{Q_MAX} (the format's range)")
    raw = values.astype(np.int64)
    y, z = raw[..., n_x : n_x + n_g], raw[..., n_x + n_g :]
    if np.any(y < 0):
        raise InputError("state: the multipliers y must be >= 0")
    if np.any(y > rail_y) or np.any(np.abs(z) > rail_z):
        raise InputError("state: y and z must be within their rails")
    return raw
