/*
 * gfo_messages.c - the text of the core's error codes and statuses (gfo_error_message,
 * gfo_status_message; see gfo.h). Kept apart from gfo.c so that a firmware that reports codes
 * only links none of this text: the core's flash budget holds without it.
 */
#include "gfo.h"

const char *gfo_error_message(gfo_error error)
{
    switch (error) {
    case GFO_OK: return "no error";
    case GFO_ERR_NULL: return "a required pointer is NULL";
    case GFO_ERR_CONTACTS: return "the number of contacts must be between 1 and GFO_MAX_CONTACTS";
    case GFO_ERR_FACETS: return "facets: 1 (paraboloid), 3 .. GFO_MAX_FACETS (pyramid)";
    case GFO_ERR_MODEL: return "unknown friction model";
    case GFO_ERR_STEP: return "every step must be > 0, and every y step at most 1 (GFO_Q_ONE)";
    case GFO_ERR_RANGE: return "out of range: constants too large to accumulate, -2^31, or past a rail";
    case GFO_ERR_SIZE: return "the buffer length does not match the problem";
    case GFO_ERR_MAX_STEPS: return "max_steps must be at least 1";
    case GFO_ERR_TOLERANCE: return "the tolerance must be >= 0";
    case GFO_ERR_MULTIPLIER: return "the multipliers y must be >= 0";
    case GFO_ERR_NOT_READY: return "not initialised: call gfo_init";
    case GFO_ERR_RAIL: return "a rail <= 0, or rail_y without rail_z";
    case GFO_ERR_ENVELOPE: return "an envelope bound < 0";
    case GFO_ERR_FRICTION: return "dual map: mu, c >= 0 (the paraboloid's mu >= 1 LSB), gains in (0, GFO_Q_ONE]";
    }
    return "unknown error code";
}

const char *gfo_status_message(gfo_status status)
{
    switch (status) {
    case GFO_CONVERGED: return "converged";
    case GFO_MAX_STEPS: return "not converged: max_steps ran out";
    case GFO_SATURATED: return "saturated: a clip, or a rail held the last step";
    case GFO_OUTSIDE_ENVELOPE: return "outside the envelope";
    }
    return "unknown status";
}
