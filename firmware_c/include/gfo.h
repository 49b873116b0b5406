/*
 * gfo.h - the fixed-point core of the Xia-Wang-Fok grasping-force network (gfonet).
 *
 * The only header a user includes. Every symbol, macro and type starts with gfo_ / GFO_.
 *
 * Number format: every signal and every constant is a signed 32-bit integer `gfo_q` holding
 * value * 2^GFO_FRAC_BITS (Q(31-F).F with F = GFO_FRAC_BITS). Products are formed exactly in
 * 64 bits and narrowed back to 32 bits with one rule: round half up (floor(v + 1/2)), then
 * saturate to [-GFO_Q_MAX, GFO_Q_MAX] (symmetric: -2^31 is never produced, so negation is
 * always safe). Every saturation is counted in gfo_info. No floating point, no allocation, no
 * library beyond <stdint.h> and <stddef.h>; results are identical on every target.
 *
 * The problem is the scaled grasp problem (forces in units of a reference force, lengths in units
 * of a reference length); the Python package `fixedpoint` computes all constants, including the
 * per-integrator steps, and the scaling back to physical units.
 *
 * One step of the map (x first, then y and z from the new x; all updates of a group from the
 * old values of that group), with hx, hy, hz the per-integrator steps, written as the affine
 * iteration the Python side folds it into:
 *
 *     x+ = [ Wxx x + Wxz z - hx grad_g(x) y - hx q ]     Wxx = I - hx Q, Wxz = hx G'
 *     y+ = y + [ hy * ( max(y + g(x+), 0) - y ) ]         0 < hy <= 1 keeps y >= 0 exactly
 *     z+ = [ z + Wzx x+ - hz f_ext ]                       Wzx = -hz G
 *
 * [.] is one rounding (half up) of an exact 64-bit sum to Q.F, then saturation. The weights
 * weight_xx = Wxx, weight_xz = Wxz, weight_zx = Wzx and step_mu = hx mu come from the Python side,
 * each product of a step and a constant rounded once there; the identity in Wxx is exact. So a row
 * of x or z is one multiply-accumulate per weight, one rounding and one saturation. hx q and
 * hz f_ext are formed exactly; the paraboloid's grad_g y = (2 x1 y, 2 x2 y, -mu y) and the
 * pyramid's facet sums sum_j cos_j y_j, sum_j sin_j y_j are rounded to Q.F before their step hx
 * multiplies them.
 *
 * Rails (anti-windup): y and z are pure integrators of constraint violations, so a load the
 * forces cannot balance winds them up without bound, and wound-up multipliers make the x rows
 * unstable (the paraboloid's curvature 2 y), which then keeps them wound up after the load comes
 * back. As an analog integrator is clamped at its rail, each step holds y in [0, rail_y] and z in
 * [-rail_z, rail_z] (the y target max(y + g, 0) is clipped at rail_y before hy scales it, so y never
 * passes it; z+ is clipped after its rounding). x needs no rail: Q > 0 makes it a leaky integrator
 * (its own weight 1 - hx Q_ii), bounded by the format's range. A clamp at a rail below the format's
 * range is counted in gfo_info.clamps, a clip at the format's range in gfo_info.saturations.
 *
 * Momentum (gfo_problem.momentum nonzero; firmware_c/README.md): every dual integrator gets a delay
 * element holding its value of the previous step, d_prev (d = y, z), and each step runs the map
 * above from the extrapolated duals instead of d:
 *
 *     d^ = [ d + beta_k (d - d_prev) ],  y^ held in [0, rail_y], z^ in [-rail_z, rail_z]
 *     beta_k = GFO_Q_ONE - floor(3 GFO_Q_ONE / (k + 2)),  k = min(steps since the restart + 1, GFO_MOMENTUM_STEPS)
 *
 * ([.] as above: exact in 64 bits, one rounding; a clip or a rail counted as in the step), then the
 * restart test: when sum_j c(d+_j - d^_j) c(d+_j - d_j) < 0, with c() holding a difference within
 * +-GFO_RESTART_CLIP LSBs so that the sum cannot overflow, the next step has k = 1 (beta = 0); so it
 * has after a step in which no dual changed by more than GFO_MOMENTUM_QUIET LSBs (the duals are at
 * their rounding floor, where beta near 1 only amplifies rounding: without this rule the integer map
 * can end in an oscillation of hundreds of LSBs that the test never restarts).
 * gfo_init, gfo_reset, gfo_set_state and gfo_set_wrench forget the momentum: d_prev = d, k = 1 next.
 * A change (gfo_run) is still measured from the state before the step, d, not from d^. The steps
 * and weights are the plain map's; fixedpoint sets them for momentum (constant steps, see
 * docs/fixedpoint.md).
 *
 * The dual map (GFO_PYRAMID_DUAL: the pyramid with Q = I, q = 0; circuit/dual_network.py): six
 * integrators z, the whitened grasp matrix G~ = L^-1 G (L L' = G G') as weights and one projection
 * per contact; the forces x are its output, there are no multipliers y:
 *
 *     v_i = [ (G~' z^)_i ]              weight_xz = G~' (n x 6), one rounding per entry
 *     x_i = P_i(v_i)                    the nearest point of contact i's pyramid, a fixed branch rule
 *                                       (gfo.c, gfo_project): facet j = argmax of cos_j v1 + sin_j v2,
 *                                       inside, facet plane, edge ray or origin; constants only
 *     z+  = [ z^ + Wzx x - f~ ]         weight_zx = -G~ (6 x n), f~ = L^-1 f_ext exact in 64 bits
 *
 * z^ = z without momentum, the momentum's extrapolation with it (the same delay elements, beta_k,
 * restart and quiet rule as above, on the six z). gfo_set_wrench applies `whiten` to the wrench,
 * so f_ext is passed in the core's units as for the other models. A change (gfo_run) is the
 * larger of the gradient z+ - z^ (as applied: clipped, or held at rail_z) and, with momentum, the
 * step z+ - z (a slow drift keeps the gradient at a few LSBs while beta near 1 carries z on); the
 * forces x are outputs and not counted. The state is (x, z), 3m + 6 values.
 * Read: weight_xz, weight_zx, mu (c_i), facet_cos, facet_sin and the six fields at the end of
 * gfo_problem; rail_y must be NULL, rail_z may be given alone; weight_xx, q, step_* are not read.
 *
 * The paraboloid's dual map (GFO_PARABOLOID_DUAL: |t|^2 <= mu n with Q = I, q = 0, facets = 0): the
 * same map with x_i = P_i(v_i) the nearest point of contact i's paraboloid, computed in integers
 * (gfo.c, gfo_project_paraboloid): v inside (|w|^2 <= mu s, exact) is kept; outside, x = (g w, n)
 * with the gain g = 1 / (1 + 2 l) in (0, 1] the root of the cubic 2 R g^3 + (mu - 2 s) g - mu = 0,
 * R = floor(|w|^2 / mu) (one 64-bit division), found by a fixed search: the scale e (g in
 * (2^-(e+1), 2^-e], at most GFO_PARABOLOID_SCALES tests) and then 29 halvings of a 30-bit mantissa,
 * so every g is known to about 2^-29 of itself; t = [g w], n = [R g^2] (clipped at the range,
 * counted). At most 59 tests of the cubic per contact and step, each a few 64-bit products, no
 * overflow (gfo.c). Read: weight_xz,
 * weight_zx, whiten, mu (each >= 1); rail_z may be given alone.
 *
 * Friction models: GFO_PARABOLOID, g_i = x_i1^2 + x_i2^2 - mu_i x_i3 (mu is the scaled mu/s), and
 * GFO_PYRAMID, g_ij = cos_j x_i1 + sin_j x_i2 - c_i x_i3 with c_i = mu_i cos(pi/K). The smoothed
 * cone is not offered: see firmware_c/README.md.
 */
#ifndef GFO_H
#define GFO_H

#include <stddef.h>
#include <stdint.h>

#ifndef GFO_FRAC_BITS
#define GFO_FRAC_BITS 24
#endif
#if GFO_FRAC_BITS < 8 || GFO_FRAC_BITS > 29
#error "GFO_FRAC_BITS must be between 8 and 29"
#endif

#ifndef GFO_MAX_CONTACTS
#define GFO_MAX_CONTACTS 32
#endif
#ifndef GFO_MAX_FACETS
#define GFO_MAX_FACETS 32
#endif
#if GFO_MAX_CONTACTS < 1 || GFO_MAX_FACETS < 3
#error "GFO_MAX_CONTACTS must be >= 1 and GFO_MAX_FACETS >= 3"
#endif

/* A signal or constant: value * 2^GFO_FRAC_BITS. */
typedef int32_t gfo_q;

#define GFO_Q_MAX INT32_MAX        /* largest magnitude a signal can hold (both signs) */
#define GFO_Q_ONE ((gfo_q)1 << GFO_FRAC_BITS)
#define GFO_STATE_MAX (3 * GFO_MAX_CONTACTS + GFO_MAX_CONTACTS * GFO_MAX_FACETS + 6)
#define GFO_CYCLE_FACTOR 4 /* the convergence test's cycle rule (b): see gfo_run */
#define GFO_MOMENTUM_STEPS 4096u /* momentum: beta_k is held from this k on */
#define GFO_RESTART_CLIP ((int64_t)1 << 25) /* momentum: the restart test's differences, in LSBs */
#define GFO_PARABOLOID_SCALES 30 /* GFO_PARABOLOID_DUAL: the projection's gain is found down to 2^-31 */
#define GFO_MOMENTUM_QUIET 1u /* momentum: a step with no dual change above this (LSBs) restarts */
#if GFO_MAX_CONTACTS * GFO_MAX_FACETS + 6 > 8192
#error "the restart test's sum holds at most 8192 terms of 2^50 each"
#endif
/* gfo_init's overflow bound: every accumulation's coefficient magnitudes sum to at most this. */
#define GFO_ACC_LIMIT ((int64_t)1 << 31)

/* Errors: the call could not run (negative codes; GFO_OK is 0). */
typedef enum {
    GFO_OK = 0,
    GFO_ERR_NULL = -1,        /* a required pointer is NULL */
    GFO_ERR_CONTACTS = -2,    /* contacts < 1 or > GFO_MAX_CONTACTS */
    GFO_ERR_FACETS = -3,      /* pyramid facets < 3 or > GFO_MAX_FACETS */
    GFO_ERR_MODEL = -4,       /* unknown friction model */
    GFO_ERR_STEP = -5,        /* a step <= 0, or a y step > 1 */
    GFO_ERR_RANGE = -6,       /* a constant too large for overflow-free accumulation */
    GFO_ERR_SIZE = -7,        /* a buffer length that does not match the problem */
    GFO_ERR_MAX_STEPS = -8,   /* max_steps < 1 */
    GFO_ERR_TOLERANCE = -9,   /* tolerance < 0 */
    GFO_ERR_MULTIPLIER = -10, /* a state with a negative multiplier y */
    GFO_ERR_NOT_READY = -11,  /* the solver was not initialised with gfo_init */
    GFO_ERR_RAIL = -12,       /* a rail <= 0, or only one of rail_y and rail_z given */
    GFO_ERR_ENVELOPE = -13,   /* an envelope bound < 0 */
    GFO_ERR_FRICTION = -14    /* GFO_PYRAMID_DUAL: a mu or c below 0, or a gain outside (0, GFO_Q_ONE];
                                 GFO_PARABOLOID_DUAL: a mu below 1 LSB */
} gfo_error;

/* Outcomes: how a run that did run ended. */
typedef enum {
    GFO_CONVERGED = 0,       /* the convergence test passed (see gfo_run) */
    GFO_MAX_STEPS = 1,       /* max_steps ran without passing the convergence test */
    GFO_SATURATED = 2,       /* a signal saturated during the run, or a rail held a y or z in the
                                last step: the forces are not to be trusted */
    GFO_OUTSIDE_ENVELOPE = 3 /* the wrench is outside the problem's envelope: the core ran (its rails
                                hold the state), the forces are not the optimum for this load */
} gfo_status;

typedef enum { GFO_PARABOLOID = 1, GFO_PYRAMID = 2, GFO_PYRAMID_DUAL = 3, GFO_PARABOLOID_DUAL = 4 } gfo_model;

/* The scaled problem: all arrays belong to the caller (they can be const data in flash) and must
 * outlive the solver. Sizes: n = 3 * contacts, n_g = contacts * facets. */
typedef struct {
    gfo_model model;
    int32_t contacts;       /* m, 1 .. GFO_MAX_CONTACTS */
    int32_t facets;         /* K for GFO_PYRAMID(_DUAL) (3 .. GFO_MAX_FACETS); 1 for GFO_PARABOLOID, 0 for
                               GFO_PARABOLOID_DUAL */
    int32_t q_diagonal;     /* nonzero: Q is diagonal, and weight_xx holds only its n diagonal entries */
    const gfo_q *weight_xx; /* 1 - hx_i Q_ii on the diagonal, -hx_i Q_ij off it: n x n row-major (or n) */
    const gfo_q *q;         /* n */
    const gfo_q *weight_xz; /* hx_i G_ri: n x 6 row-major (G' with row i scaled by hx_i) */
    const gfo_q *weight_zx; /* -hz_r G_rj: 6 x n row-major (-G with row r scaled by hz_r) */
    const gfo_q *mu;        /* m: the paraboloid's mu_i (scaled: mu / force unit), or the pyramid's
                               mu_i cos(pi/K) */
    const gfo_q *step_mu;   /* m: hx_(3i+2) mu_i, the normal row's step times mu_i */
    const gfo_q *facet_cos; /* K: cos(2 pi j / K); pyramid only (may be NULL otherwise) */
    const gfo_q *facet_sin; /* K: sin(2 pi j / K); pyramid only (may be NULL otherwise) */
    const gfo_q *step_x;    /* n,   each > 0 */
    const gfo_q *step_y;    /* n_g, each in (0, GFO_Q_ONE] */
    const gfo_q *step_z;    /* 6,   each > 0 */
    const gfo_q *rail_y;    /* n_g: y_j <= rail_y[j], each > 0 (NULL with rail_z: the format's range) */
    const gfo_q *rail_z;    /* 6: |z_r| <= rail_z[r], each > 0; rail_y and rail_z both given or both NULL */
    const gfo_q *envelope;  /* 2: the largest |f_ext force| and |f_ext torque| the design holds, scaled
                               units (each >= 0); NULL: no envelope (the status never says outside) */
    int32_t momentum;       /* nonzero: momentum with restart on the dual integrators (see above) */
    /* GFO_PYRAMID_DUAL only (may be NULL otherwise; "The dual map" above): */
    const gfo_q *whiten;     /* 6 x 6 row-major: L^-1, the load's weight (f~ = L^-1 f_ext), every entry read */
    const gfo_q *edge_cos;   /* K: cos((2j + 1) pi / K), edge j between facets j and j + 1 */
    const gfo_q *edge_sin;   /* K: sin((2j + 1) pi / K) */
    const gfo_q *edge_mu;    /* m: mu_i, the edge rays' slope (mu holds c_i = mu_i cos(pi/K)), >= 0 */
    const gfo_q *facet_gain; /* m: 1 / (1 + c_i^2), in (0, GFO_Q_ONE] */
    const gfo_q *edge_gain;  /* m: 1 / (1 + mu_i^2), in (0, GFO_Q_ONE] */
} gfo_problem;

/* What the last gfo_run did. */
typedef struct {
    gfo_status status;
    uint32_t steps;        /* steps run in this call */
    uint32_t saturations;  /* signals clipped in this call (stops counting at UINT32_MAX) */
    uint32_t last_residual; /* largest |change| of a signal in the last step, in LSBs (see gfo_run) */
    uint32_t clamps;       /* signals held at their rail (rail_y, rail_z) in this call */
} gfo_info;

/* The solver: state kept between calls (warm start). Treat the fields as private. */
typedef struct {
    const gfo_problem *problem;
    uint32_t ready;
    gfo_q x[3 * GFO_MAX_CONTACTS];
    gfo_q y[GFO_MAX_CONTACTS * GFO_MAX_FACETS];
    gfo_q z[6];
    gfo_q wrench[6];
    gfo_q work[3 * GFO_MAX_CONTACTS];      /* the new x while a dense Q's rows still read the old */
    int64_t x_bias[3 * GFO_MAX_CONTACTS];  /* rounding offset - hx q */
    int64_t x_start[3 * GFO_MAX_CONTACTS]; /* x_bias - hx grad_g(x) y: where a step's x rows start */
    int64_t z_bias[6];                     /* rounding offset - hz f_ext: where the z rows start */
    const gfo_q *rail_y, *rail_z;          /* the problem's rails, or one GFO_Q_MAX read for all */
    int32_t rail_stride;                   /* 1 with the problem's rails, 0 with the format's range */
    uint32_t z_low[6], z_span[6];          /* 2^31 - rail_z and 2 rail_z: the z rows' one-test range */
    int32_t outside;                       /* nonzero: the wrench is outside the envelope */
    gfo_q snapshot[GFO_STATE_MAX];         /* the state two steps back, for the cycle test */
    gfo_q dual_prev[GFO_MAX_CONTACTS * GFO_MAX_FACETS + 6]; /* momentum: (y, z) before the step, n_g + 6 */
    gfo_q dual_hat[GFO_MAX_CONTACTS * GFO_MAX_FACETS + 6];  /* momentum: (y^, z^) of the step */
    uint32_t since_restart;                /* momentum: steps since the restart, at most GFO_MOMENTUM_STEPS */
    uint32_t x_change;                     /* the last step's largest |change| of an x */
} gfo_solver;

/* Check the problem (sizes, steps, rails, envelope, and that every accumulation fits 64 bits for
 * any signal values) and start cold: x = y = z = 0, wrench = 0. */
gfo_error gfo_init(gfo_solver *solver, const gfo_problem *problem);

/* Back to the cold start (state zero, no momentum), keeping the problem and the wrench. */
gfo_error gfo_reset(gfo_solver *solver);

/* Set the scaled external wrench f_ext (6 values: force, then torque / reference length). With an
 * envelope, a wrench whose force part has f1^2 + f2^2 + f3^2 > envelope[0]^2 or whose torque part
 * has t1^2 + t2^2 + t3^2 > envelope[1]^2 (exact in 64 bits) is outside: it is still set and run,
 * and every gfo_run ends GFO_OUTSIDE_ENVELOPE until a wrench inside is set. Forgets the momentum
 * (a new load starts without it). */
gfo_error gfo_set_wrench(gfo_solver *solver, const gfo_q wrench[6]);

/* Run up to max_steps steps, stopping at the first step that passes the convergence test
 * (tolerance >= 0, in LSBs). A change is an integrator's input times its step as the step applies
 * it: hx times the stationarity Q x + q + grad_g y - G' z, hy times the projection
 * max(y + g, 0) - y, hz times the equilibrium G x + f_ext, each rounded to Q.F (and clipped where
 * the signal saturates or held at its rail). The test passes after a step
 *   (a) in which no signal (x, y or z) changed by more than tolerance, or
 *   (b) in which no signal changed by more than GFO_CYCLE_FACTOR * tolerance, after two such steps
 *       in a row within this call, and every signal is within tolerance of its value two steps
 *       back: a limit cycle of period 2 (or 1) a few LSBs wide, which rounding can sustain forever
 *       and (a) would never accept, while a state that drifts by more than tolerance / 2 per step
 *       is still refused. (b) is checked every other step of such a run.
 * The map ends in a limit cycle of about one LSB, so a tolerance of 0 may never pass; 1 is the
 * natural choice. `info` may be NULL. The outcome is in info->status: GFO_OUTSIDE_ENVELOPE first,
 * then GFO_SATURATED (a clip at the format's range anywhere in the run, or a rail holding a y or
 * a z in the last step), then converged or max steps. info->last_residual is the last step's largest
 * change (above tolerance when (b) passed). */
gfo_error gfo_run(gfo_solver *solver, uint32_t max_steps, int32_t tolerance, gfo_info *info);

/* Copy the 3m contact forces x (contact by contact, [t1, t2, n] in the contact frame). */
gfo_error gfo_get_forces(const gfo_solver *solver, gfo_q *forces, size_t length);

/* The whole state u = (x, y, z), length 3m + n_g + 6 (the dual map: (x, z), 3m + 6); setting it
 * checks y >= 0, no value is -2^31, and y and z within their rails; it forgets the momentum
 * (d_prev = the new duals). */
gfo_error gfo_get_state(const gfo_solver *solver, gfo_q *state, size_t length);
gfo_error gfo_set_state(gfo_solver *solver, const gfo_q *state, size_t length);

/* Readable texts (static strings), defined in gfo_messages.c: link it only where text is wanted. */
const char *gfo_error_message(gfo_error error);
const char *gfo_status_message(gfo_status status);

/* The compiled number of fraction bits (for bindings that check their format). */
int32_t gfo_frac_bits(void);

#endif /* GFO_H */
