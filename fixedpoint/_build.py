"""cffi builder of the binding ``fixedpoint._gfo`` (out-of-line API mode), run by the normal
install through ``setup.py``'s ``cffi_modules``: the C core is compiled with the compiler and the
flags below, in its default format (GFO_FRAC_BITS from gfo.h)."""

from cffi import FFI

# paths relative to the project root, where setuptools runs the build
CORE_SOURCES = ["firmware_c/src/gfo.c", "firmware_c/src/gfo_messages.c"]
CORE_INCLUDE = "firmware_c/include"

ffibuilder = FFI()
ffibuilder.cdef("""
typedef int32_t gfo_q;
typedef enum { GFO_OK, GFO_ERR_NULL, GFO_ERR_CONTACTS, GFO_ERR_FACETS, GFO_ERR_MODEL, GFO_ERR_STEP,
               GFO_ERR_RANGE, GFO_ERR_SIZE, GFO_ERR_MAX_STEPS, GFO_ERR_TOLERANCE, GFO_ERR_MULTIPLIER,
               GFO_ERR_NOT_READY, GFO_ERR_RAIL, GFO_ERR_ENVELOPE, GFO_ERR_FRICTION, ... } gfo_error;
typedef enum { GFO_CONVERGED, GFO_MAX_STEPS, GFO_SATURATED, GFO_OUTSIDE_ENVELOPE, ... } gfo_status;
typedef enum { GFO_PARABOLOID, GFO_PYRAMID, GFO_PYRAMID_DUAL, GFO_PARABOLOID_DUAL, ... } gfo_model;
#define GFO_FRAC_BITS ...
#define GFO_MAX_CONTACTS ...
#define GFO_MAX_FACETS ...
#define GFO_Q_MAX ...
#define GFO_CYCLE_FACTOR ...
#define GFO_ACC_LIMIT ...
#define GFO_MOMENTUM_STEPS ...
#define GFO_RESTART_CLIP ...
#define GFO_MOMENTUM_QUIET ...
#define GFO_PARABOLOID_SCALES ...
typedef struct {
    gfo_model model; int32_t contacts; int32_t facets; int32_t q_diagonal;
    const gfo_q *weight_xx; const gfo_q *q; const gfo_q *weight_xz; const gfo_q *weight_zx; const gfo_q *mu;
    const gfo_q *step_mu;
    const gfo_q *facet_cos; const gfo_q *facet_sin;
    const gfo_q *step_x; const gfo_q *step_y; const gfo_q *step_z;
    const gfo_q *rail_y; const gfo_q *rail_z; const gfo_q *envelope; int32_t momentum;
    const gfo_q *whiten; const gfo_q *edge_cos; const gfo_q *edge_sin; const gfo_q *edge_mu;
    const gfo_q *facet_gain; const gfo_q *edge_gain;
    ...;
} gfo_problem;
typedef struct { gfo_status status; uint32_t steps; uint32_t saturations; uint32_t last_residual; uint32_t clamps;
                 ...; } gfo_info;
typedef struct { ...; } gfo_solver;
gfo_error gfo_init(gfo_solver *solver, const gfo_problem *problem);
gfo_error gfo_reset(gfo_solver *solver);
gfo_error gfo_set_wrench(gfo_solver *solver, const gfo_q wrench[6]);
gfo_error gfo_run(gfo_solver *solver, uint32_t max_steps, int32_t tolerance, gfo_info *info);
gfo_error gfo_get_forces(const gfo_solver *solver, gfo_q *forces, size_t length);
gfo_error gfo_get_state(const gfo_solver *solver, gfo_q *state, size_t length);
gfo_error gfo_set_state(gfo_solver *solver, const gfo_q *state, size_t length);
const char *gfo_error_message(gfo_error error);
const char *gfo_status_message(gfo_status status);
int32_t gfo_frac_bits(void);
""")
ffibuilder.set_source(
    "fixedpoint._gfo",
    '#include "gfo.h"',
    sources=CORE_SOURCES,
    include_dirs=[CORE_INCLUDE],
    extra_compile_args=["-std=c99", "-O2"],
)

if __name__ == "__main__":
    ffibuilder.compile(verbose=True)
