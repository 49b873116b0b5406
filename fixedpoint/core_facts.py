"""The C core's facts, read once from the compiled core (``fixedpoint._gfo``, built from gfo.h):
the friction-model codes, the status codes and their names, the overflow bound of gfo_init,
the cycle factor of gfo_run's convergence test and the momentum's hold and restart clip. Every
Python module takes them from here, so that they cannot drift from gfo.h (tests/test_core_facts.py reads the header to check it)."""

from __future__ import annotations

from fixedpoint._gfo import lib

PARABOLOID = int(lib.GFO_PARABOLOID)  # gfo_model
PYRAMID = int(lib.GFO_PYRAMID)
PYRAMID_DUAL = int(lib.GFO_PYRAMID_DUAL)  # the dual map (gfo.h, "The dual map")
PARABOLOID_DUAL = int(lib.GFO_PARABOLOID_DUAL)  # the paraboloid's dual map (gfo.h)
PARABOLOID_SCALES = int(lib.GFO_PARABOLOID_SCALES)  # its projection's largest scale e (gain down to 2^-31)
ACC_LIMIT = int(lib.GFO_ACC_LIMIT)  # largest coefficient magnitude sum of an accumulation
CYCLE_FACTOR = int(lib.GFO_CYCLE_FACTOR)  # gfo_run's rule (b): largest change <= CYCLE_FACTOR * tolerance
MOMENTUM_STEPS = int(lib.GFO_MOMENTUM_STEPS)  # momentum: beta_k held from this k on
RESTART_CLIP = int(lib.GFO_RESTART_CLIP)  # momentum: the restart test's differences held within +-this
MOMENTUM_QUIET = int(lib.GFO_MOMENTUM_QUIET)  # momentum: a step with no dual change above this restarts
CONVERGED = int(lib.GFO_CONVERGED)  # gfo_status
MAX_STEPS = int(lib.GFO_MAX_STEPS)
SATURATED = int(lib.GFO_SATURATED)
OUTSIDE_ENVELOPE = int(lib.GFO_OUTSIDE_ENVELOPE)
STATUS_NAMES = {
    CONVERGED: "converged",
    MAX_STEPS: "max_steps",
    SATURATED: "saturated",
    OUTSIDE_ENVELOPE: "outside_envelope",
}
