/*
 * gfo.c - the fixed-point core (see gfo.h for the map, the number format and the API).
 *
 * Overflow: gfo_init checks that, for every accumulation, the sum of the magnitudes of its
 * coefficients (a term that adds a 32-bit value times a constant counts the constant's magnitude;
 * hx q and hz f_ext count hx and hz) is at most 2^31. Since
 * every signal is at most 2^31 - 1 in magnitude, every sum of products then stays below 2^62
 * whatever the signal values (the paraboloid's g below 2^62 + 2^61), and with the rounding
 * offset the accumulations start from (below 2^60) below 2^63: no overflow can happen anywhere.
 */
#include "gfo.h"

#define GFO_READY 0x6766u /* "gf": set by gfo_init */
#define GFO_ACC_LIMIT ((int64_t)1 << 31) /* largest allowed coefficient magnitude sum */

/* ---- fixed-point helpers ------------------------------------------------------------------- */

/* The step's helpers must be inlined for speed (-Os alone keeps them as calls); GFO_INLINE asks
 * GCC and Clang for it and is plain `static inline` elsewhere. */
#if defined(__GNUC__)
#define GFO_INLINE static inline __attribute__((always_inline))
#else
#define GFO_INLINE static inline
#endif

/* A helper with several copies per contact: inlined for speed, except when the build optimises for
 * size (GCC and Clang define __OPTIMIZE_SIZE__ under -Os), where one out-of-line copy saves far
 * more text than its calls cost. */
#if defined(__OPTIMIZE_SIZE__)
#define GFO_ROW_HELPER static
#else
#define GFO_ROW_HELPER GFO_INLINE
#endif

/* Count one clip; the counter stops at UINT32_MAX. */
static void gfo_count_clip(uint32_t *clips)
{
    if (*clips < UINT32_MAX) {
        ++*clips;
    }
}

/* The end of the range a clipped value goes to (GFO_Q_MAX if above, -GFO_Q_MAX if below), the
 * clip counted; out of line, so that the inlined fast paths stay short. */
static gfo_q gfo_clip(int above, uint32_t *clips)
{
    gfo_count_clip(clips);
    return above ? GFO_Q_MAX : -GFO_Q_MAX;
}

/* Rounding and saturation in one test. For 1 <= k <= 30 and the offset c(k) = GFO_Q_MAX 2^k +
 * 2^(k-1), a value v with |v| <= 2^62 + 2^61 (every accumulation of the step) rounds half up to
 * r = floor(v / 2^k + 1/2) in [-GFO_Q_MAX, GFO_Q_MAX] exactly when t = v + c(k), computed
 * modulo 2^64, is below (2 GFO_Q_MAX + 1) 2^k (a v below the range wraps t to at least 2^63),
 * and then r = floor(t / 2^k) - GFO_Q_MAX: one unsigned comparison tests both ends, and no
 * negative number is ever shifted. The step's accumulators start from c(F) (gfo_solver's biases), so their t is
 * the accumulator itself. */
#define GFO_OFFSET(k) (((uint64_t)GFO_Q_MAX << (k)) + ((uint64_t)1 << ((k) - 1)))

/* r from t = v + c(k) (see GFO_OFFSET), clamped to [-GFO_Q_MAX, GFO_Q_MAX], a clip counted. */
GFO_INLINE gfo_q gfo_narrow_offset(uint64_t t, int k, uint32_t *clips)
{
    if (t >= (((uint64_t)2 * GFO_Q_MAX + 1) << k)) {
        return gfo_clip(t < ((uint64_t)1 << 63), clips);
    }
    return (gfo_q)((int64_t)(t >> k) - GFO_Q_MAX);
}

/* floor(v / 2^k + 1/2) clamped to [-GFO_Q_MAX, GFO_Q_MAX], a clip counted; |v| <= 2^62 + 2^61. */
GFO_INLINE gfo_q gfo_round_narrow(int64_t v, int k, uint32_t *clips)
{
    return gfo_narrow_offset((uint64_t)v + GFO_OFFSET(k), k, clips);
}

/* A 64-bit accumulator with 2F fraction bits back to a Q.F signal: round half up, saturate. */
GFO_INLINE gfo_q gfo_narrow(int64_t acc, uint32_t *clips)
{
    return gfo_round_narrow(acc, GFO_FRAC_BITS, clips);
}

/* a * b for two Q.F numbers, rounded half up and saturated. */
GFO_INLINE gfo_q gfo_mul(gfo_q a, gfo_q b, uint32_t *clips)
{
    return gfo_narrow((int64_t)a * b, clips);
}

/* a - b clamped to [-GFO_Q_MAX, GFO_Q_MAX] (a clip is counted), for a and b in that range. The
 * bounds b - GFO_Q_MAX (b >= 0) and b + GFO_Q_MAX (b < 0) cannot overflow, and a - b is only
 * formed when it is in range. */
GFO_INLINE gfo_q gfo_sub(gfo_q a, gfo_q b, uint32_t *clips)
{
    if (b >= 0 ? a < b - GFO_Q_MAX : a > b + GFO_Q_MAX) {
        return gfo_clip(b < 0, clips);
    }
    return a - b;
}

static int64_t gfo_abs64(gfo_q v)
{
    return v < 0 ? -(int64_t)v : (int64_t)v;
}

/* max(largest, |v|) for largest >= 0; safe: narrowed signals and y differences are never -2^31. */
GFO_INLINE int32_t gfo_larger(int32_t largest, gfo_q v)
{
    const int32_t magnitude = v < 0 ? -v : v;
    return magnitude > largest ? magnitude : largest;
}

/* ---- sizes and checks ----------------------------------------------------------------------- */

static int32_t gfo_state_size(const gfo_problem *p)
{
    return 3 * p->contacts + p->contacts * p->facets + 6;
}

static gfo_error gfo_check_steps(const gfo_q *steps, int32_t count, gfo_q largest)
{
    int32_t i;
    for (i = 0; i < count; ++i) {
        if (steps[i] <= 0 || steps[i] > largest) {
            return GFO_ERR_STEP;
        }
    }
    return GFO_OK;
}

/* The coefficient magnitude sum of each accumulation, against GFO_ACC_LIMIT. */
static gfo_error gfo_check_range(const gfo_problem *p)
{
    const int32_t n = 3 * p->contacts;
    int32_t i, j, r;
    int64_t facet_sum[2] = {0, 0};

    if (p->model == GFO_PYRAMID) {
        for (j = 0; j < p->facets; ++j) {
            facet_sum[0] += gfo_abs64(p->facet_cos[j]);
            facet_sum[1] += gfo_abs64(p->facet_sin[j]);
        }
    }
    if (facet_sum[0] > GFO_ACC_LIMIT || facet_sum[1] > GFO_ACC_LIMIT) {
        return GFO_ERR_RANGE; /* the facet sums sum_j cos_j y_j and sum_j sin_j y_j */
    }
    for (i = 0; i < p->contacts; ++i) {
        int64_t mu = gfo_abs64(p->mu[i]);
        if (p->model == GFO_PARABOLOID && mu > (GFO_ACC_LIMIT >> 1)) {
            return GFO_ERR_RANGE; /* keeps g's mu * x3 below 2^61 */
        }
        if (p->model == GFO_PYRAMID) {
            for (j = 0; j < p->facets; ++j) {
                if (gfo_abs64(p->facet_cos[j]) + gfo_abs64(p->facet_sin[j]) + mu > GFO_ACC_LIMIT) {
                    return GFO_ERR_RANGE;
                }
            }
        }
    }
    for (i = 0; i < n; ++i) { /* the x rows: hx Q x + hx q + hx grad_g y - hx G' z */
        const int64_t step = gfo_abs64(p->step_x[i]), step_mu = gfo_abs64(p->step_mu[i / 3]);
        int64_t sum = step; /* hx q */
        if (p->q_diagonal) {
            sum += gfo_abs64(p->step_Q[i]);
        } else {
            for (j = 0; j < n; ++j) {
                sum += gfo_abs64(p->step_Q[(size_t)i * (size_t)n + (size_t)j]);
            }
        }
        for (r = 0; r < 6; ++r) {
            sum += gfo_abs64(p->step_Gt[(size_t)i * 6 + (size_t)r]);
        }
        if (i % 3 < 2) {
            sum += step; /* hx times the rounded 2 x_t y or facet sum */
        } else {
            sum += p->model == GFO_PARABOLOID ? step_mu : (int64_t)p->facets * step_mu;
        }
        if (sum > GFO_ACC_LIMIT) {
            return GFO_ERR_RANGE;
        }
    }
    for (r = 0; r < 6; ++r) { /* the z rows: hz G x + hz f_ext */
        int64_t sum = gfo_abs64(p->step_z[r]);
        for (j = 0; j < n; ++j) {
            sum += gfo_abs64(p->step_G[(size_t)r * (size_t)n + (size_t)j]);
        }
        if (sum > GFO_ACC_LIMIT) {
            return GFO_ERR_RANGE;
        }
    }
    return GFO_OK;
}

static gfo_error gfo_check_problem(const gfo_problem *p)
{
    gfo_error e;
    if (p->step_Q == NULL || p->q == NULL || p->step_Gt == NULL || p->step_G == NULL || p->mu == NULL ||
        p->step_mu == NULL || p->step_x == NULL || p->step_y == NULL || p->step_z == NULL) {
        return GFO_ERR_NULL;
    }
    if (p->contacts < 1 || p->contacts > GFO_MAX_CONTACTS) {
        return GFO_ERR_CONTACTS;
    }
    if (p->model == GFO_PARABOLOID) {
        if (p->facets != 1) {
            return GFO_ERR_FACETS;
        }
    } else if (p->model == GFO_PYRAMID) {
        if (p->facets < 3 || p->facets > GFO_MAX_FACETS) {
            return GFO_ERR_FACETS;
        }
        if (p->facet_cos == NULL || p->facet_sin == NULL) {
            return GFO_ERR_NULL;
        }
    } else {
        return GFO_ERR_MODEL;
    }
    e = gfo_check_steps(p->step_x, 3 * p->contacts, GFO_Q_MAX);
    if (e == GFO_OK) {
        e = gfo_check_steps(p->step_y, p->contacts * p->facets, GFO_Q_ONE);
    }
    if (e == GFO_OK) {
        e = gfo_check_steps(p->step_z, 6, GFO_Q_MAX);
    }
    return e == GFO_OK ? gfo_check_range(p) : e;
}

static gfo_error gfo_check_solver(const gfo_solver *solver)
{
    if (solver == NULL) {
        return GFO_ERR_NULL;
    }
    return solver->ready == GFO_READY && solver->problem != NULL ? GFO_OK : GFO_ERR_NOT_READY;
}

/* ---- the map -------------------------------------------------------------------------------- */

/* The paraboloid's g_i = x1^2 + x2^2 - mu x3. The squares are summed unsigned (exact, < 2^63)
 * and capped at 2^62: beyond it g saturates anyway (F <= 29, |mu| <= 2^30), so the cap changes
 * nothing but keeps the accumulator in range. */
GFO_INLINE gfo_q gfo_paraboloid_g(const gfo_q *x, gfo_q mu, uint32_t *clips)
{
    const uint64_t cap = (uint64_t)1 << 62;
    uint64_t squares = (uint64_t)((int64_t)x[0] * x[0]) + (uint64_t)((int64_t)x[1] * x[1]);
    if (squares > cap) {
        squares = cap;
    }
    return gfo_narrow((int64_t)squares - (int64_t)mu * x[2], clips);
}

/* The part of x row i's increment that every model shares, hx_i (q_i + (Q x)_i - (G' z)_i), exact
 * with 2F fraction bits, plus the offset c(F); neg_z holds -z. Out of line under -Os: on Cortex-M4
 * its three inlined copies per contact cost some 370 B of text, the calls about 9 instructions per
 * step (m = 3; docs/footprint.md). */
GFO_ROW_HELPER int64_t gfo_x_common(const gfo_solver *s, const gfo_q neg_z[6], int32_t i, int32_t n)
{
    const gfo_problem *p = s->problem;
    const gfo_q *column = &p->step_Gt[(size_t)i * 6], *x = s->x;
    int64_t acc = s->x_bias[i];
    if (p->q_diagonal) {
        acc += (int64_t)p->step_Q[i] * x[i];
    } else {
        const gfo_q *row = &p->step_Q[(size_t)i * (size_t)n];
        int32_t j;
        for (j = 0; j < n; ++j) {
            acc += (int64_t)row[j] * x[j];
        }
    }
    return acc + (int64_t)column[0] * neg_z[0] + (int64_t)column[1] * neg_z[1] + (int64_t)column[2] * neg_z[2] +
           (int64_t)column[3] * neg_z[3] + (int64_t)column[4] * neg_z[4] + (int64_t)column[5] * neg_z[5];
}

/* Narrow x row i's accumulator to its increment, fold it into the largest, and apply it: with a
 * diagonal Q a row reads no other x, so x_i is updated at once; otherwise the increment waits in
 * work until every row has read the old x. */
GFO_INLINE int32_t gfo_x_update(gfo_solver *s, int32_t i, int64_t acc, int32_t largest, uint32_t *clips)
{
    const gfo_q change = gfo_narrow_offset((uint64_t)acc, GFO_FRAC_BITS, clips);
    if (s->problem->q_diagonal) {
        s->x[i] = gfo_sub(s->x[i], change, clips);
    } else {
        s->work[i] = change;
    }
    return gfo_larger(largest, change);
}

/* y row update from its constraint value g: y + hy (max(y + g, 0) - y) lies between y and
 * max(y + g, 0) >= 0. With y >= 0, y + g >= -GFO_Q_MAX always, and it exceeds GFO_Q_MAX exactly
 * when g > GFO_Q_MAX - y. The step's product hy r (hy <= 1, |r| <= GFO_Q_MAX) never clips. */
GFO_INLINE int32_t gfo_y_update(gfo_q *y, gfo_q g, gfo_q step, int32_t largest, uint32_t *clips)
{
    gfo_q target, change;
    if (g > GFO_Q_MAX - *y) {
        target = gfo_clip(1, clips);
    } else {
        target = *y + g > 0 ? *y + g : 0;
    }
    change = gfo_mul(step, target - *y, clips);
    *y += change;
    return gfo_larger(largest, change);
}

/* One step of the map; returns the largest |increment| (the integrators' inputs times their
 * steps: stationarity, projection and equilibrium), in LSBs. */
static int32_t gfo_step(gfo_solver *s, uint32_t *clips)
{
    const gfo_problem *p = s->problem;
    const int32_t m = p->contacts, k = p->facets, n = 3 * m;
    int32_t i, j, r, contact, largest = 0;
    gfo_q neg_z[6];

    for (r = 0; r < 6; ++r) {
        neg_z[r] = -s->z[r]; /* safe: signals are never -2^31 */
    }

    /* x: every residual from the old state (rows 3c, 3c+1, 3c+2 are contact c's t1, t2, n) */
    for (contact = 0, i = 0; contact < m; ++contact, i += 3) {
        int64_t acc0 = gfo_x_common(s, neg_z, i, n);
        int64_t acc1 = gfo_x_common(s, neg_z, i + 1, n);
        int64_t acc2 = gfo_x_common(s, neg_z, i + 2, n);
        const gfo_q step_mu = p->step_mu[contact];
        if (p->model == GFO_PARABOLOID) {
            /* d g / d x_t = 2 x_t: 2 x_t y, rounded to Q.F, times hx */
            const gfo_q y = s->y[contact];
            acc0 += (int64_t)gfo_round_narrow((int64_t)s->x[i] * y, GFO_FRAC_BITS - 1, clips) * p->step_x[i];
            acc1 += (int64_t)gfo_round_narrow((int64_t)s->x[i + 1] * y, GFO_FRAC_BITS - 1, clips) * p->step_x[i + 1];
            acc2 -= (int64_t)step_mu * y;
        } else {
            /* the facet sums, rounded to Q.F, times hx */
            const gfo_q *y = &s->y[contact * k];
            int64_t sum_cos = 0, sum_sin = 0;
            for (j = 0; j < k; ++j) {
                sum_cos += (int64_t)p->facet_cos[j] * y[j];
                sum_sin += (int64_t)p->facet_sin[j] * y[j];
                acc2 -= (int64_t)step_mu * y[j];
            }
            acc0 += (int64_t)gfo_narrow(sum_cos, clips) * p->step_x[i];
            acc1 += (int64_t)gfo_narrow(sum_sin, clips) * p->step_x[i + 1];
        }
        largest = gfo_x_update(s, i, acc0, largest, clips);
        largest = gfo_x_update(s, i + 1, acc1, largest, clips);
        largest = gfo_x_update(s, i + 2, acc2, largest, clips);
    }
    if (!p->q_diagonal) {
        for (i = 0; i < n; ++i) {
            s->x[i] = gfo_sub(s->x[i], s->work[i], clips);
        }
    }

    /* y from the new x */
    for (contact = 0; contact < m; ++contact) {
        const gfo_q *x = &s->x[3 * contact];
        if (p->model == GFO_PARABOLOID) {
            largest = gfo_y_update(&s->y[contact], gfo_paraboloid_g(x, p->mu[contact], clips), p->step_y[contact],
                                   largest, clips);
        } else {
            const int64_t normal = -(int64_t)p->mu[contact] * x[2];
            for (j = 0; j < k; ++j) {
                const int32_t row = contact * k + j;
                const gfo_q g = gfo_narrow((int64_t)p->facet_cos[j] * x[0] + (int64_t)p->facet_sin[j] * x[1] + normal,
                                           clips);
                largest = gfo_y_update(&s->y[row], g, p->step_y[row], largest, clips);
            }
        }
    }

    /* z from the new x: three columns (one contact) per pass */
    for (r = 0; r < 6; ++r) {
        const gfo_q *row = &p->step_G[(size_t)r * (size_t)n], *x = s->x, *end = s->x + n;
        int64_t acc = s->z_bias[r];
        gfo_q change;
        while (x != end) {
            acc += (int64_t)row[0] * x[0] + (int64_t)row[1] * x[1] + (int64_t)row[2] * x[2];
            row += 3;
            x += 3;
        }
        change = gfo_narrow_offset((uint64_t)acc, GFO_FRAC_BITS, clips);
        largest = gfo_larger(largest, change);
        s->z[r] = gfo_sub(s->z[r], change, clips);
    }
    return largest;
}

/* ---- public API ----------------------------------------------------------------------------- */

static void gfo_zero_state(gfo_solver *solver)
{
    size_t i;
    for (i = 0; i < sizeof solver->x / sizeof solver->x[0]; ++i) {
        solver->x[i] = 0;
        solver->work[i] = 0;
    }
    for (i = 0; i < sizeof solver->y / sizeof solver->y[0]; ++i) {
        solver->y[i] = 0;
    }
    for (i = 0; i < 6; ++i) {
        solver->z[i] = 0;
    }
}

/* Where an accumulation of the step starts: step * value (exact, 2F fraction bits) plus the
 * rounding offset c(F). */
static int64_t gfo_bias(gfo_q step, gfo_q value)
{
    return (int64_t)step * value + (int64_t)GFO_OFFSET(GFO_FRAC_BITS);
}

static void gfo_store_wrench(gfo_solver *solver, const gfo_q wrench[6])
{
    int32_t i;
    for (i = 0; i < 6; ++i) {
        solver->wrench[i] = wrench[i];
        solver->z_bias[i] = gfo_bias(solver->problem->step_z[i], wrench[i]);
    }
}

gfo_error gfo_init(gfo_solver *solver, const gfo_problem *problem)
{
    static const gfo_q no_wrench[6] = {0, 0, 0, 0, 0, 0};
    gfo_error e;
    int32_t i;
    if (solver == NULL || problem == NULL) {
        return GFO_ERR_NULL;
    }
    solver->ready = 0;
    e = gfo_check_problem(problem);
    if (e != GFO_OK) {
        return e;
    }
    solver->problem = problem;
    gfo_zero_state(solver);
    for (i = 0; i < 3 * problem->contacts; ++i) {
        solver->x_bias[i] = gfo_bias(problem->step_x[i], problem->q[i]);
    }
    gfo_store_wrench(solver, no_wrench);
    solver->ready = GFO_READY;
    return GFO_OK;
}

gfo_error gfo_reset(gfo_solver *solver)
{
    gfo_error e = gfo_check_solver(solver);
    if (e == GFO_OK) {
        gfo_zero_state(solver);
    }
    return e;
}

gfo_error gfo_set_wrench(gfo_solver *solver, const gfo_q wrench[6])
{
    gfo_error e = gfo_check_solver(solver);
    if (e != GFO_OK) {
        return e;
    }
    if (wrench == NULL) {
        return GFO_ERR_NULL;
    }
    gfo_store_wrench(solver, wrench);
    return GFO_OK;
}

gfo_error gfo_run(gfo_solver *solver, uint32_t max_steps, int32_t tolerance, gfo_info *info)
{
    gfo_error e = gfo_check_solver(solver);
    uint32_t steps = 0, clips = 0;
    int32_t residual = 0;
    gfo_status status = GFO_MAX_STEPS;
    if (e != GFO_OK) {
        return e;
    }
    if (max_steps < 1) {
        return GFO_ERR_MAX_STEPS;
    }
    if (tolerance < 0) {
        return GFO_ERR_TOLERANCE;
    }
    while (steps < max_steps) {
        residual = gfo_step(solver, &clips);
        ++steps;
        if (residual <= tolerance) {
            status = GFO_CONVERGED;
            break;
        }
    }
    if (clips > 0) {
        status = GFO_SATURATED;
    }
    if (info != NULL) {
        info->status = status;
        info->steps = steps;
        info->saturations = clips;
        info->last_residual = residual;
    }
    return GFO_OK;
}

gfo_error gfo_get_forces(const gfo_solver *solver, gfo_q *forces, size_t length)
{
    gfo_error e = gfo_check_solver(solver);
    size_t i;
    if (e != GFO_OK) {
        return e;
    }
    if (forces == NULL) {
        return GFO_ERR_NULL;
    }
    if (length != (size_t)(3 * solver->problem->contacts)) {
        return GFO_ERR_SIZE;
    }
    for (i = 0; i < length; ++i) {
        forces[i] = solver->x[i];
    }
    return GFO_OK;
}

gfo_error gfo_get_state(const gfo_solver *solver, gfo_q *state, size_t length)
{
    gfo_error e = gfo_check_solver(solver);
    size_t i, n, n_g;
    if (e != GFO_OK) {
        return e;
    }
    if (state == NULL) {
        return GFO_ERR_NULL;
    }
    if (length != (size_t)gfo_state_size(solver->problem)) {
        return GFO_ERR_SIZE;
    }
    n = (size_t)(3 * solver->problem->contacts);
    n_g = (size_t)(solver->problem->contacts * solver->problem->facets);
    for (i = 0; i < n; ++i) {
        state[i] = solver->x[i];
    }
    for (i = 0; i < n_g; ++i) {
        state[n + i] = solver->y[i];
    }
    for (i = 0; i < 6; ++i) {
        state[n + n_g + i] = solver->z[i];
    }
    return GFO_OK;
}

gfo_error gfo_set_state(gfo_solver *solver, const gfo_q *state, size_t length)
{
    gfo_error e = gfo_check_solver(solver);
    size_t i, n, n_g;
    if (e != GFO_OK) {
        return e;
    }
    if (state == NULL) {
        return GFO_ERR_NULL;
    }
    if (length != (size_t)gfo_state_size(solver->problem)) {
        return GFO_ERR_SIZE;
    }
    n = (size_t)(3 * solver->problem->contacts);
    n_g = (size_t)(solver->problem->contacts * solver->problem->facets);
    for (i = 0; i < length; ++i) {
        if (i >= n && i < n + n_g && state[i] < 0) {
            return GFO_ERR_MULTIPLIER;
        }
        if (state[i] < -GFO_Q_MAX) {
            return GFO_ERR_RANGE; /* -2^31: outside the symmetric signal range */
        }
    }
    for (i = 0; i < n; ++i) {
        solver->x[i] = state[i];
    }
    for (i = 0; i < n_g; ++i) {
        solver->y[i] = state[n + i];
    }
    for (i = 0; i < 6; ++i) {
        solver->z[i] = state[n + n_g + i];
    }
    return GFO_OK;
}

const char *gfo_error_message(gfo_error error)
{
    switch (error) {
    case GFO_OK: return "no error";
    case GFO_ERR_NULL: return "a required pointer is NULL";
    case GFO_ERR_CONTACTS: return "the number of contacts must be between 1 and GFO_MAX_CONTACTS";
    case GFO_ERR_FACETS: return "facets must be 1 for the paraboloid and between 3 and GFO_MAX_FACETS for the pyramid";
    case GFO_ERR_MODEL: return "unknown friction model (expected GFO_PARABOLOID or GFO_PYRAMID)";
    case GFO_ERR_STEP: return "every step must be > 0, and every y step at most 1 (GFO_Q_ONE)";
    case GFO_ERR_RANGE: return "a value is out of range: a constant too large for overflow-free accumulation, or -2^31";
    case GFO_ERR_SIZE: return "the buffer length does not match the problem";
    case GFO_ERR_MAX_STEPS: return "max_steps must be at least 1";
    case GFO_ERR_TOLERANCE: return "the tolerance must be >= 0";
    case GFO_ERR_MULTIPLIER: return "the multipliers y must be >= 0";
    case GFO_ERR_NOT_READY: return "the solver is not initialised (call gfo_init first)";
    }
    return "unknown error code";
}

const char *gfo_status_message(gfo_status status)
{
    switch (status) {
    case GFO_CONVERGED: return "converged: the largest increment of a step is within the tolerance";
    case GFO_MAX_STEPS: return "not converged: max_steps ran out";
    case GFO_SATURATED: return "saturated: a signal was clipped during the run (scale the problem down)";
    }
    return "unknown status";
}

int32_t gfo_frac_bits(void)
{
    return GFO_FRAC_BITS;
}
