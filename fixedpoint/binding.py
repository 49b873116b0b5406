"""The C core from Python, through the cffi module ``fixedpoint._gfo`` that the install builds.

``CCore`` works in raw Q-format integers, one call per C entry point; error codes become
``CoreError`` exceptions carrying the code and the core's own message (gfo_error_message).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from circuit.errors import InputError
from fixedpoint._gfo import ffi, lib
from fixedpoint.constants import FixedPointProblem, problem_arrays
from fixedpoint.core_facts import STATUS_NAMES
from fixedpoint.dual_model import DualFixedProblem
from fixedpoint.envelope_units import NO_LIMITS, CoreLimits, check_raw_state
from fixedpoint.qformat import FormatError

COMPILED_FRAC_BITS = int(lib.GFO_FRAC_BITS)
MAX_CONTACTS = int(lib.GFO_MAX_CONTACTS)


class CoreError(RuntimeError):
    """The core refused a call: ``code`` is the gfo_error value, the message is the core's."""

    def __init__(self, code: int, where: str):
        self.code = code
        super().__init__(f"{where}: {ffi.string(lib.gfo_error_message(code)).decode()} (gfo_error {code})")


def _check(code: int, where: str) -> None:
    if code != lib.GFO_OK:
        raise CoreError(code, where)


def check_compiled_format(frac_bits: int) -> None:
    if frac_bits != COMPILED_FRAC_BITS:
        raise FormatError(
            f"frac_bits: the compiled core uses {COMPILED_FRAC_BITS} fraction bits, not "
            f"{frac_bits}; use fixedpoint.model.BitTrueModel for other formats, or "
            f"rebuild with -DGFO_FRAC_BITS={frac_bits}"
        )


def _arrays(fixed: FixedPointProblem | DualFixedProblem) -> dict[str, np.ndarray]:
    return fixed.arrays() if isinstance(fixed, DualFixedProblem) else problem_arrays(fixed)


@dataclass(frozen=True)
class CoreInfo:
    """gfo_info of one run: status name, steps, saturations, last_residual (LSBs), message, clamps
    (signals held at their rails)."""

    status: str
    steps: int
    saturations: int
    last_residual: int
    message: str
    clamps: int = 0


class CCore:
    """One C solver (gfo_solver) on one fixed-point problem (the primal map's or the dual map's),
    with its rails and envelope (``limits``; none by default); state kept between calls."""

    def __init__(self, fixed: FixedPointProblem | DualFixedProblem, limits: CoreLimits = NO_LIMITS):
        check_compiled_format(fixed.frac_bits)
        if limits.rail_y is not None and limits.rail_y.size != fixed.n_g:
            # the core reads n_g rails: a shorter buffer would be read past its end
            raise InputError(f"limits.rail_y: expected {fixed.n_g} values (m K), got {limits.rail_y.size}")
        self.fixed, self.limits = fixed, limits
        diagonal = fixed.q_diagonal
        # the C struct points into these buffers: keep them alive with the solver
        self._buffers = {
            name: ffi.new("gfo_q[]", [int(v) for v in np.ravel(value)] or [0])
            for name, value in {**_arrays(fixed), **limits.arrays()}.items()
        }
        self._problem = ffi.new("gfo_problem *")
        self._problem.model = fixed.model
        self._problem.contacts = fixed.m
        self._problem.facets = fixed.facets
        self._problem.q_diagonal = int(diagonal)
        self._problem.momentum = int(fixed.momentum)
        for name, buffer in self._buffers.items():
            setattr(self._problem, name, buffer)
        self._solver = ffi.new("gfo_solver *")
        self._info = ffi.new("gfo_info *")
        _check(lib.gfo_init(self._solver, self._problem), "gfo_init")

    def reset(self) -> None:
        _check(lib.gfo_reset(self._solver), "gfo_reset")

    def set_wrench(self, raw) -> None:
        values = [int(v) for v in np.asarray(raw, dtype=np.int64).reshape(6)]
        _check(lib.gfo_set_wrench(self._solver, ffi.new("gfo_q[6]", values)), "gfo_set_wrench")

    def run(self, max_steps: int, tolerance: int = 0) -> CoreInfo:
        if max_steps < 0 or max_steps > 2**32 - 1:
            raise InputError(f"max_steps: must be between 1 and 2^32 - 1, got {max_steps}")
        if not -(2**31) <= tolerance < 2**31:
            raise InputError(f"tolerance: must fit 32 bits, got {tolerance}")
        _check(lib.gfo_run(self._solver, max_steps, tolerance, self._info), "gfo_run")
        info = self._info
        return CoreInfo(
            STATUS_NAMES[int(info.status)],
            int(info.steps),
            int(info.saturations),
            int(info.last_residual),
            ffi.string(lib.gfo_status_message(info.status)).decode(),
            int(info.clamps),
        )

    @property
    def forces(self) -> np.ndarray:
        out = ffi.new("gfo_q[]", 3 * self.fixed.m)
        _check(lib.gfo_get_forces(self._solver, out, 3 * self.fixed.m), "gfo_get_forces")
        return np.frombuffer(ffi.buffer(out), dtype=np.int32).astype(np.int64)

    @property
    def state(self) -> np.ndarray:
        n = self.fixed.state_size
        out = ffi.new("gfo_q[]", n)
        _check(lib.gfo_get_state(self._solver, out, n), "gfo_get_state")
        return np.frombuffer(ffi.buffer(out), dtype=np.int32).astype(np.int64)

    @state.setter
    def state(self, raw) -> None:
        values = check_raw_state(raw, 3 * self.fixed.m, *self.limits.rails(self.fixed.n_g))
        if values.ndim != 1:
            raise InputError(f"state: expected one state of {self.fixed.state_size} values, got shape {values.shape}")
        _check(
            lib.gfo_set_state(self._solver, ffi.new("gfo_q[]", [int(v) for v in values]), values.size), "gfo_set_state"
        )
