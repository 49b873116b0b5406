/*
 * gfo.c - the fixed-point core (see gfo.h for the map, the number format and the API).
 *
 * Overflow: gfo_init checks that, for every accumulation, the sum of the magnitudes of its
 * coefficients (a term that adds a 32-bit value times a constant counts the constant's magnitude;
 * hx q and hz f_ext count hx and hz, z's own term 1) is at most 2^31. Since every signal is at
 * most 2^31 - 1 in magnitude, every sum of products then stays below 2^62 whatever the signal
 * values (the paraboloid's g below 2^62 + 2^61), and with the rounding offset the accumulations
 * start from (below 2^61) below 2^63: no overflow can happen anywhere.
 */
#include "gfo.h"

#define GFO_READY 0x6766u /* "gf": set by gfo_init */

/* ---- fixed-point helpers ------------------------------------------------------------------- */

/* The step's helpers must be inlined for speed (-Os alone keeps them as calls); GFO_INLINE asks
 * GCC and Clang for it and is plain `static inline` elsewhere. */
#if defined(__GNUC__)
#define GFO_INLINE static inline __attribute__((always_inline))
#define GFO_OUT_OF_LINE static __attribute__((noinline))
#else
#define GFO_INLINE static inline
#define GFO_OUT_OF_LINE static
#endif

/* Count one clip or clamp; the counter stops at UINT32_MAX. The step's counters are two words:
 * counts[0] clips at the format's range (gfo_info.saturations), counts[1] clamps at a rail below it
 * (gfo_info.clamps). */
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

/* Rounding and saturation from one shifted word. For 1 <= k <= 29 and the offset
 * c(k) = 2^31 2^k + 2^(k-1) (below 2^61), a value v with |v| <= 2^62 + 2^61 (every accumulation of
 * the step) rounds half up to r = floor(v / 2^k + 1/2) = floor(t / 2^k) - 2^31, where t = v + c(k)
 * is taken modulo 2^64. r is in [-GFO_Q_MAX, GFO_Q_MAX] exactly when 2^k <= t < 2^(32+k): t's high
 * word is below 2^k, and its low 32 bits after the shift, w, are not 0. A v above the range leaves
 * t below 2^63 with a high word of at least 2^k; a v below it wraps t to at least 2^63 (high word
 * at least 2^31) or leaves w = 0. No negative number is ever shifted, and r is w - 2^31, one add.
 * The step's accumulators start from c(F) (the solver's biases), so their t is the accumulator
 * itself. */
#define GFO_OFFSET(k) (((uint64_t)1 << (31 + (k))) + ((uint64_t)1 << ((k) - 1)))

/* r from t = v + c(k) (see GFO_OFFSET), clamped to [-GFO_Q_MAX, GFO_Q_MAX], a clip counted. */
GFO_INLINE gfo_q gfo_narrow_offset(uint64_t t, int k, uint32_t *clips)
{
    const uint32_t high = (uint32_t)(t >> 32), w = (uint32_t)(t >> k);
    if (high >= ((uint32_t)1 << k) || w == 0) {
        return gfo_clip(high >= ((uint32_t)1 << k) && high < ((uint32_t)1 << 31), clips);
    }
    return (gfo_q)((int64_t)w - ((int64_t)1 << 31));
}

/* A z row's value from t (see GFO_OFFSET), outside [-rail, rail] or the format's range: clipped to
 * the range (a clip counted), then held at the rail (a clamp counted). Out of line: rare. */
static gfo_q gfo_hold_z(uint64_t t, gfo_q rail, uint32_t *counts)
{
    const uint32_t high = (uint32_t)(t >> 32), w = (uint32_t)(t >> GFO_FRAC_BITS);
    gfo_q value = (gfo_q)((int64_t)w - ((int64_t)1 << 31));
    if (high >= ((uint32_t)1 << GFO_FRAC_BITS) || w == 0) {
        value = gfo_clip(high >= ((uint32_t)1 << GFO_FRAC_BITS) && high < ((uint32_t)1 << 31), counts);
    }
    if (value > rail || value < -rail) {
        gfo_count_clip(counts + 1);
        value = value > 0 ? rail : -rail;
    }
    return value;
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

static int64_t gfo_abs64(gfo_q v)
{
    return v < 0 ? -(int64_t)v : (int64_t)v;
}

/* A y target past its rail: the rail, counted as a clip when the rail is the format's range. */
static gfo_q gfo_hold_y(gfo_q rail, uint32_t *counts)
{
    gfo_count_clip(rail == GFO_Q_MAX ? counts : counts + 1);
    return rail;
}


/* max(largest, |after - before|) for two signals (the difference can need all 32 bits). */
GFO_INLINE uint32_t gfo_larger_change(uint32_t largest, gfo_q before, gfo_q after)
{
    const uint32_t change = before >= after ? (uint32_t)before - (uint32_t)after : (uint32_t)after - (uint32_t)before;
    return change > largest ? change : largest;
}

/* ---- sizes and checks ----------------------------------------------------------------------- */

/* Nonzero for the dual maps (GFO_PYRAMID_DUAL, GFO_PARABOLOID_DUAL) */
static int gfo_is_dual(const gfo_problem *p)
{
    return p->model == GFO_PYRAMID_DUAL || p->model == GFO_PARABOLOID_DUAL;
}

/* n_g, the number of multipliers y: m K for the pyramid, m for the paraboloid, none for the dual maps */
static int32_t gfo_multipliers(const gfo_problem *p)
{
    return gfo_is_dual(p) ? 0 : p->contacts * p->facets;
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

/* sum_i |v_i| over count values */
static int64_t gfo_abs_sum(const gfo_q *v, int32_t count)
{
    int64_t sum = 0;
    int32_t i;
    for (i = 0; i < count; ++i) {
        sum += gfo_abs64(v[i]);
    }
    return sum;
}

/* The coefficient magnitude sum of each accumulation, against GFO_ACC_LIMIT. */
static gfo_error gfo_check_range(const gfo_problem *p)
{
    const int32_t m = p->contacts, k = p->facets, n = 3 * m, xx_length = p->q_diagonal ? 1 : n;
    int32_t contact, i, j, r;

    if (p->model == GFO_PYRAMID && (gfo_abs_sum(p->facet_cos, k) > GFO_ACC_LIMIT ||
                                    gfo_abs_sum(p->facet_sin, k) > GFO_ACC_LIMIT)) {
        return GFO_ERR_RANGE; /* the facet sums sum_j cos_j y_j and sum_j sin_j y_j */
    }
    for (contact = 0, i = 0; contact < m; ++contact) {
        const int64_t mu = gfo_abs64(p->mu[contact]), step_mu = gfo_abs64(p->step_mu[contact]);
        if (p->model == GFO_PARABOLOID && mu > (GFO_ACC_LIMIT >> 1)) {
            return GFO_ERR_RANGE; /* keeps g's mu * x3 below 2^61 */
        }
        for (j = 0; p->model == GFO_PYRAMID && j < k; ++j) {
            if (gfo_abs64(p->facet_cos[j]) + gfo_abs64(p->facet_sin[j]) + mu > GFO_ACC_LIMIT) {
                return GFO_ERR_RANGE; /* a facet's g */
            }
        }
        for (r = 0; r < 3; ++r, ++i) { /* the x rows: Wxx x + Wxz z - hx grad_g y - hx q */
            const int64_t step = gfo_abs64(p->step_x[i]);
            /* hx times the rounded 2 x_t y or facet sum (t1, t2), hx mu times each multiplier (n) */
            const int64_t gradient = r < 2 ? step : (int64_t)k * step_mu;
            const gfo_q *xx = &p->weight_xx[(size_t)i * (size_t)xx_length];
            if (step + gradient + gfo_abs_sum(xx, xx_length) + gfo_abs_sum(&p->weight_xz[(size_t)i * 6], 6) >
                GFO_ACC_LIMIT) {
                return GFO_ERR_RANGE;
            }
        }
    }
    for (r = 0; r < 6; ++r) { /* the z rows: z + Wzx x - hz f_ext */
        if (GFO_Q_ONE + gfo_abs64(p->step_z[r]) + gfo_abs_sum(&p->weight_zx[(size_t)r * (size_t)n], n) >
            GFO_ACC_LIMIT) {
            return GFO_ERR_RANGE;
        }
    }
    return GFO_OK;
}

/* Rails each > 0 (given together or not at all), envelope bounds each >= 0. */
static gfo_error gfo_check_limits(const gfo_problem *p)
{
    if ((p->rail_y == NULL) != (p->rail_z == NULL)) {
        return GFO_ERR_RAIL;
    }
    if (p->rail_y != NULL && (gfo_check_steps(p->rail_y, p->contacts * p->facets, GFO_Q_MAX) != GFO_OK ||
                              gfo_check_steps(p->rail_z, 6, GFO_Q_MAX) != GFO_OK)) {
        return GFO_ERR_RAIL;
    }
    if (p->envelope != NULL && (p->envelope[0] < 0 || p->envelope[1] < 0)) {
        return GFO_ERR_ENVELOPE;
    }
    return GFO_OK;
}

/* sum_j |v_j| of each of `rows` rows of `count` values at most GFO_ACC_LIMIT */
static int gfo_rows_fit(const gfo_q *v, int32_t rows, int32_t count)
{
    int32_t r;
    for (r = 0; r < rows; ++r) {
        if (gfo_abs_sum(&v[(size_t)r * (size_t)count], count) > GFO_ACC_LIMIT) {
            return 0;
        }
    }
    return 1;
}

/* Every value of v in [low, high] */
static int gfo_within(const gfo_q *v, int32_t count, gfo_q low, gfo_q high)
{
    int32_t i;
    for (i = 0; i < count; ++i) {
        if (v[i] < low || v[i] > high) {
            return 0;
        }
    }
    return 1;
}

/* The dual map's constants (gfo.h, "The dual map"). Accumulations: a v row sums its weight_xz
 * row times z; a facet's d_j - c v3 and an edge's cos_b v1 + sin_b v2 their coefficients; a z row
 * z, its weight_zx row times x and its whiten row times the wrench. The facet plane's
 * v_k 2^F - s n_k and the edge's mu t + v3 2^F have two terms of at most 2^29 and 2^31 - 1 times a
 * signal, below 2^62 + 2^60 for any constants, and the other products are single: no check. */
static gfo_error gfo_check_dual(const gfo_problem *p)
{
    const int32_t m = p->contacts, k = p->facets;
    int32_t contact, j;
    if (p->facet_cos == NULL || p->facet_sin == NULL || p->edge_cos == NULL || p->edge_sin == NULL ||
        p->edge_mu == NULL || p->facet_gain == NULL || p->edge_gain == NULL) {
        return GFO_ERR_NULL;
    }
    if (k < 3 || k > GFO_MAX_FACETS) {
        return GFO_ERR_FACETS;
    }
    if (!gfo_within(p->mu, m, 0, GFO_Q_MAX) || !gfo_within(p->edge_mu, m, 0, GFO_Q_MAX) ||
        !gfo_within(p->facet_gain, m, 1, GFO_Q_ONE) || !gfo_within(p->edge_gain, m, 1, GFO_Q_ONE)) {
        return GFO_ERR_FRICTION;
    }
    for (contact = 0; contact < m; ++contact) {
        for (j = 0; j < k; ++j) {
            if (gfo_abs64(p->facet_cos[j]) + gfo_abs64(p->facet_sin[j]) + gfo_abs64(p->mu[contact]) > GFO_ACC_LIMIT) {
                return GFO_ERR_RANGE;
            }
        }
    }
    for (j = 0; j < k; ++j) {
        if (gfo_abs64(p->edge_cos[j]) + gfo_abs64(p->edge_sin[j]) > GFO_ACC_LIMIT) {
            return GFO_ERR_RANGE;
        }
    }
    return GFO_OK;
}

/* What both dual maps read: the weights, mu, whiten, rail_z alone and the envelope; the v rows and
 * the z rows (z, its weight_zx row times x, its whiten row times the wrench) within GFO_ACC_LIMIT.
 * Then the model's own: the pyramid's (gfo_check_dual), or the paraboloid's facets = 0 and every
 * mu >= 1 (gfo_project_paraboloid divides by it; its other products need no check). */
static gfo_error gfo_check_dual_maps(const gfo_problem *p)
{
    const int32_t n = 3 * p->contacts;
    int32_t j;
    if (p->weight_xz == NULL || p->weight_zx == NULL || p->mu == NULL || p->whiten == NULL) {
        return GFO_ERR_NULL;
    }
    if (p->rail_y != NULL || (p->rail_z != NULL && gfo_check_steps(p->rail_z, 6, GFO_Q_MAX) != GFO_OK)) {
        return GFO_ERR_RAIL; /* no multipliers, so no rail_y */
    }
    if (p->envelope != NULL && (p->envelope[0] < 0 || p->envelope[1] < 0)) {
        return GFO_ERR_ENVELOPE;
    }
    for (j = 0; j < 6; ++j) {
        if (GFO_Q_ONE + gfo_abs_sum(&p->weight_zx[(size_t)j * (size_t)n], n) + gfo_abs_sum(&p->whiten[j * 6], 6) >
            GFO_ACC_LIMIT) {
            return GFO_ERR_RANGE;
        }
    }
    if (!gfo_rows_fit(p->weight_xz, n, 6)) {
        return GFO_ERR_RANGE;
    }
    if (p->model == GFO_PYRAMID_DUAL) {
        return gfo_check_dual(p);
    }
    if (p->facets != 0) {
        return GFO_ERR_FACETS;
    }
    return gfo_within(p->mu, p->contacts, 1, GFO_Q_MAX) ? GFO_OK : GFO_ERR_FRICTION;
}

static gfo_error gfo_check_problem(const gfo_problem *p)
{
    gfo_error e;
    if (gfo_is_dual(p)) {
        return p->contacts < 1 || p->contacts > GFO_MAX_CONTACTS ? GFO_ERR_CONTACTS : gfo_check_dual_maps(p);
    }
    if (p->weight_xx == NULL || p->q == NULL || p->weight_xz == NULL || p->weight_zx == NULL || p->mu == NULL ||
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
    if (e == GFO_OK) {
        e = gfo_check_limits(p);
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

/* The paraboloid's g_i = x1^2 + x2^2 - mu x3. The squares sum to less than 2^63; from 2^62 on g
 * saturates whatever mu x3 (|mu| <= 2^30, F <= 29), so that case is clipped at once and the sum
 * with -mu x3 and the offset cannot overflow. */
GFO_INLINE gfo_q gfo_paraboloid_g(const gfo_q *x, gfo_q mu, uint32_t *clips)
{
    const int64_t squares = (int64_t)x[0] * x[0] + (int64_t)x[1] * x[1];
    if (squares >= (int64_t)1 << 62) {
        return gfo_clip(1, clips);
    }
    return gfo_narrow(squares + (int64_t)-mu * x[2], clips); /* safe: |mu| <= 2^30 */
}

/* Where each x row's accumulator starts this step: x_bias minus hx grad_g(x) y, exact with 2F
 * fraction bits (the tangential parts rounded to Q.F before hx multiplies them). Formed first, so
 * that the rows themselves are one loop for every model. */
GFO_INLINE void gfo_x_starts(gfo_solver *s, uint32_t *clips)
{
    const gfo_problem *p = s->problem;
    const int32_t m = p->contacts, k = p->facets;
    int32_t contact, i, j;
    for (contact = 0, i = 0; contact < m; ++contact, i += 3) {
        const gfo_q *x = &s->x[i];
        gfo_q tangential[2];
        int64_t normal = 0; /* hx mu times the sum of the contact's multipliers */
        if (p->model == GFO_PARABOLOID) {
            /* d g / d x_t = 2 x_t */
            const gfo_q y = s->y[contact];
            tangential[0] = gfo_round_narrow((int64_t)x[0] * y, GFO_FRAC_BITS - 1, clips);
            tangential[1] = gfo_round_narrow((int64_t)x[1] * y, GFO_FRAC_BITS - 1, clips);
            normal = (int64_t)p->step_mu[contact] * y;
        } else {
            const gfo_q *y = &s->y[contact * k];
            int64_t sum_cos = 0, sum_sin = 0;
            for (j = 0; j < k; ++j) {
                sum_cos += (int64_t)p->facet_cos[j] * y[j];
                sum_sin += (int64_t)p->facet_sin[j] * y[j];
                normal += (int64_t)p->step_mu[contact] * y[j];
            }
            tangential[0] = gfo_narrow(sum_cos, clips);
            tangential[1] = gfo_narrow(sum_sin, clips);
        }
        /* safe negations: narrowed values are never -2^31 */
        s->x_start[i] = s->x_bias[i] + (int64_t)-tangential[0] * p->step_x[i];
        s->x_start[i + 1] = s->x_bias[i + 1] + (int64_t)-tangential[1] * p->step_x[i + 1];
        s->x_start[i + 2] = s->x_bias[i + 2] + normal;
    }
}

/* y row update from its constraint value g: y + hy (target - y) with target = min(max(y + g, 0),
 * rail) lies between y and target, so 0 <= y <= rail holds after every step. With 0 <= y <= rail,
 * y + g >= -GFO_Q_MAX always, and it exceeds the rail exactly when g > rail - y. The step's product
 * hy r (hy <= 1, |r| <= GFO_Q_MAX) never clips. */
GFO_INLINE uint32_t gfo_y_update(gfo_q *y, gfo_q g, gfo_q step, gfo_q rail, uint32_t largest, uint32_t *clips)
{
    const gfo_q before = *y;
    gfo_q target;
    if (g > rail - before) {
        target = gfo_hold_y(rail, clips);
    } else {
        target = before + g > 0 ? before + g : 0;
    }
    *y = before + gfo_mul(step, target - before, clips);
    return gfo_larger_change(largest, before, *y);
}

/* The z rows from the new x, z+ = [z + Wzx x + (z_bias - c)]: three columns (one contact) per
 * pass, narrowed and held within its rail by one test of the shifted word w (see
 * gfo_narrow_offset): the result w - 2^31 lies in [-rail, rail] exactly when
 * w - (2^31 - rail) <= 2 rail, unsigned (w = 0 fails it too). Returns max(largest, every |z+ - z|). */
GFO_INLINE uint32_t gfo_z_rows(gfo_solver *s, uint32_t largest, uint32_t *clips)
{
    const gfo_q *weights = s->problem->weight_zx, *const end = s->x + 3 * s->problem->contacts;
    int32_t r;
    for (r = 0; r < 6; ++r) {
        const gfo_q before = s->z[r], *x = s->x;
        uint32_t w;
        int64_t acc = s->z_bias[r] + (int64_t)before * GFO_Q_ONE;
        gfo_q after;
        while (x != end) {
            acc += (int64_t)weights[0] * x[0];
            acc += (int64_t)weights[1] * x[1];
            acc += (int64_t)weights[2] * x[2];
            weights += 3;
            x += 3;
        }
        w = (uint32_t)((uint64_t)acc >> GFO_FRAC_BITS);
        if ((uint32_t)((uint64_t)acc >> 32) >= ((uint32_t)1 << GFO_FRAC_BITS) || w - s->z_low[r] > s->z_span[r]) {
            after = gfo_hold_z((uint64_t)acc, s->rail_z[r * s->rail_stride], clips);
        } else {
            after = (gfo_q)((int64_t)w - ((int64_t)1 << 31));
        }
        largest = gfo_larger_change(largest, before, after);
        s->z[r] = after;
    }
    return largest;
}

/* One step of the map; returns the largest |change| of a signal, in LSBs. `clips` is the two
 * counters of gfo_count_clip. */
static uint32_t gfo_step(gfo_solver *s, uint32_t *clips)
{
    const gfo_problem *p = s->problem;
    const int32_t m = p->contacts, k = p->facets, n = 3 * m;
    const gfo_q *const z = s->z;
    /* a diagonal Q: row i reads x_i alone, and x_i can be replaced at once */
    gfo_q *const x_out = p->q_diagonal ? s->x : s->work;
    const gfo_q *weights, *z_weights = p->weight_xz, *rails = s->rail_y;
    int32_t i, j, contact;
    uint32_t largest = 0;

    /* x: every row from the old state (rows 3c, 3c+1, 3c+2 are contact c's t1, t2, n) */
    gfo_x_starts(s, clips);
    for (i = 0; i < n; ++i, z_weights += 6) {
        const gfo_q before = s->x[i];
        int64_t acc = s->x_start[i] + (int64_t)z_weights[0] * z[0] + (int64_t)z_weights[1] * z[1] +
                      (int64_t)z_weights[2] * z[2] + (int64_t)z_weights[3] * z[3] + (int64_t)z_weights[4] * z[4] +
                      (int64_t)z_weights[5] * z[5];
        gfo_q after;
        if (p->q_diagonal) {
            acc += (int64_t)p->weight_xx[i] * before;
        } else {
            weights = &p->weight_xx[(size_t)i * (size_t)n];
            for (j = 0; j < n; ++j) {
                acc += (int64_t)weights[j] * s->x[j];
            }
        }
        after = gfo_narrow_offset((uint64_t)acc, GFO_FRAC_BITS, clips);
        largest = gfo_larger_change(largest, before, after);
        x_out[i] = after;
    }
    if (!p->q_diagonal) {
        for (i = 0; i < n; ++i) {
            s->x[i] = s->work[i];
        }
    }
    s->x_change = largest;

    /* y from the new x */
    for (contact = 0; contact < m; ++contact) {
        const gfo_q *x = &s->x[3 * contact];
        if (p->model == GFO_PARABOLOID) {
            largest = gfo_y_update(&s->y[contact], gfo_paraboloid_g(x, p->mu[contact], clips), p->step_y[contact],
                                   *rails, largest, clips);
            rails += s->rail_stride;
        } else {
            const int64_t normal = -(int64_t)p->mu[contact] * x[2];
            for (j = 0; j < k; ++j) {
                const int32_t row = contact * k + j;
                const gfo_q g = gfo_narrow((int64_t)p->facet_cos[j] * x[0] + (int64_t)p->facet_sin[j] * x[1] + normal,
                                           clips);
                largest = gfo_y_update(&s->y[row], g, p->step_y[row], *rails, largest, clips);
                rails += s->rail_stride;
            }
        }
    }

    return gfo_z_rows(s, largest, clips);
}


/* ---- the dual map (gfo.h, "The dual map") ---------------------------------------------------- */

/* [acc] out of line: the projection's roundings share one copy (code size; the projection runs
 * once per contact and step) */
GFO_OUT_OF_LINE gfo_q gfo_narrow_once(int64_t acc, uint32_t *clips)
{
    return gfo_narrow(acc, clips);
}

/* cos v1 + sin v2, exact with 2F fraction bits (|cos| + |sin| <= 2^31: below 2^62) */
GFO_INLINE int64_t gfo_lean(gfo_q cos, gfo_q sin, const gfo_q v[3])
{
    return (int64_t)cos * v[0] + (int64_t)sin * v[1];
}

/* [a 2^F - s b]: a signal less a product, one rounding (below 2^62 + 2^60, see gfo_check_dual) */
GFO_INLINE gfo_q gfo_less(gfo_q a, gfo_q s, gfo_q b, uint32_t *clips)
{
    return gfo_narrow_once((int64_t)a * GFO_Q_ONE - (int64_t)s * b, clips);
}

/* x = the nearest point of contact `contact`'s pyramid to v, by circuit/dual_network.py's rule:
 * facet j of largest d_j = cos_j v1 + sin_j v2 (the first on a tie); v itself when d_j <= c v3;
 * else the side k = j + 1 when d_(j+1) >= d_(j-1), else j - 1, and facet j's plane point
 * p = v - [[d_j - c v3] / (1 + c^2)] (cos_j, sin_j, -c) when it satisfies facet k exactly; else the
 * edge b between j and k, r = (mu cos_b, mu sin_b, 1): x = a / (1 + mu^2) r with
 * a = [mu [cos_b v1 + sin_b v2] + v3], or the origin when a <= 0. Every [.] one rounding. */
static void gfo_project(const gfo_problem *p, int32_t contact, const gfo_q v[3], gfo_q *x, uint32_t *clips)
{
    const int32_t k = p->facets;
    const gfo_q c = p->mu[contact], mu = p->edge_mu[contact];
    int32_t i, j = 0, next, prev, side, edge;
    int64_t best = gfo_lean(p->facet_cos[0], p->facet_sin[0], v);
    gfo_q along, scaled, plane[3];
    for (i = 1; i < k; ++i) {
        const int64_t d = gfo_lean(p->facet_cos[i], p->facet_sin[i], v);
        if (d > best) {
            best = d;
            j = i;
        }
    }
    best -= (int64_t)c * v[2]; /* the excess d_j - c v3: below 2^62 (gfo_check_dual) */
    if (best <= 0) {
        x[0] = v[0], x[1] = v[1], x[2] = v[2];
        return;
    }
    next = j + 1 < k ? j + 1 : 0;
    prev = j > 0 ? j - 1 : k - 1;
    side = gfo_lean(p->facet_cos[next], p->facet_sin[next], v) >= gfo_lean(p->facet_cos[prev], p->facet_sin[prev], v)
               ? next
               : prev;
    scaled = gfo_narrow_once((int64_t)gfo_narrow_once(best, clips) * p->facet_gain[contact], clips);
    plane[0] = gfo_less(v[0], scaled, p->facet_cos[j], clips);
    plane[1] = gfo_less(v[1], scaled, p->facet_sin[j], clips);
    plane[2] = gfo_less(v[2], scaled, -c, clips); /* safe: c >= 0 */
    if (gfo_lean(p->facet_cos[side], p->facet_sin[side], plane) - (int64_t)c * plane[2] <= 0) {
        x[0] = plane[0], x[1] = plane[1], x[2] = plane[2];
        return;
    }
    edge = side == next ? j : prev; /* edge e lies between facets e and e + 1 */
    along = gfo_narrow_once((int64_t)mu * gfo_narrow_once(gfo_lean(p->edge_cos[edge], p->edge_sin[edge], v), clips) +
                           (int64_t)v[2] * GFO_Q_ONE,
                       clips);
    along = along > 0 ? gfo_narrow_once((int64_t)along * p->edge_gain[contact], clips) : 0;
    scaled = gfo_narrow_once((int64_t)along * mu, clips);
    x[0] = gfo_narrow_once((int64_t)scaled * p->edge_cos[edge], clips);
    x[1] = gfo_narrow_once((int64_t)scaled * p->edge_sin[edge], clips);
    x[2] = along;
}

/* ---- the paraboloid's projection (gfo.h, "The paraboloid's dual map") -------------------------- */

#define GFO_GAIN_BITS 30
#define GFO_GAIN_ONE ((int64_t)1 << GFO_GAIN_BITS)

/* a / 2^k rounded toward zero, for |a| < 2^63 and 0 <= k <= 62 (no negative number is shifted) */
GFO_INLINE int64_t gfo_toward_zero(int64_t a, int k)
{
    return a < 0 ? -(int64_t)((uint64_t)-a >> k) : (int64_t)((uint64_t)a >> k);
}

/* The cubic's test at g = gain 2^-(30 + e) (gain in [2^29, 2^30], e <= GFO_PARABOLOID_SCALES):
 * nonzero when 2 R g^3 + (mu - 2 s) g >= mu, i.e. when g is at or beyond the root. Times 2^30 and
 * with r = R >> 2e, g3 = [[gain^2 / 2^30] gain / 2^30] (floors, <= 2^30):
 *     2 r g3 / 2^e >= need = mu 2^30 - trunc(slope gain / 2^e),   slope = mu - 2 s,
 * where |slope gain| < 3 2^61 and need lies in (-3 2^61, 2^63). r g3 is formed from r's high and low
 * 31 bits: r >> 31 < 2^32, so (r >> 31) g3 < 2^62; when it reaches 2^31, r g3 >= 2^62 and R g^2 >=
 * 2^32 raw, beyond the n = R g*^2 <= |v| < 2^32 of the root: g is beyond it, the test holds. Else
 * r g3 < 2^62 + 2^61 and the comparison is exact. */
GFO_INLINE int gfo_beyond_root(int64_t r, int64_t slope, gfo_q mu, int64_t gain, int e)
{
    const int64_t g3 = (((gain * gain) >> GFO_GAIN_BITS) * gain) >> GFO_GAIN_BITS;
    const int64_t need = ((int64_t)mu << GFO_GAIN_BITS) - gfo_toward_zero(slope * gain, e);
    const int64_t high = (r >> 31) * g3;
    int64_t cubic;
    if (need <= 0 || high >= ((int64_t)1 << 31)) {
        return 1;
    }
    cubic = (high << 31) + (r & 0x7fffffff) * g3;
    return e == 0 ? cubic >= (need + 1) >> 1 : (cubic >> (e - 1)) >= need;
}

/* [g w] for g = gain 2^-(30 + e): |w| gain / 2^(30 + e) rounded half away from zero, w's sign
 * (|w| gain + 2^(29 + e) < 2^61 + 2^59) */
GFO_INLINE gfo_q gfo_shrink(gfo_q w, int64_t gain, int e)
{
    const int64_t size = ((gfo_abs64(w) * gain) + ((int64_t)1 << (GFO_GAIN_BITS - 1 + e))) >> (GFO_GAIN_BITS + e);
    return (gfo_q)(w < 0 ? -size : size);
}

/* x = the nearest point of the paraboloid |t|^2 <= mu n to v = (w, s) (gfo.h, "The paraboloid's
 * dual map"), mu >= 1. |w|^2 < 2^63 and mu s are exact: v inside is kept. Outside, R = |w|^2 / mu;
 * the scale e is the largest (up to GFO_PARABOLOID_SCALES) with the test true at g = 2^-e (true at
 * e = 0: R >= s as |w|^2 > mu s), then 29 halvings of the gain in [2^29, 2^30] keep the test false
 * at lo and true at hi, and x = ([g w], [r gain^2 / 2^60]) at g = hi 2^-(30 + e): the root's
 * n = R g^2 = r (gain / 2^30)^2, with r = R >> 2e and g2 = [gain^2 / 2^30] in [2^28, 2^30], formed
 * as t's r g3 is (r's high part times g2 below 2^62; from 2^31 on, n is beyond the range: clipped,
 * counted, as an n above GFO_Q_MAX is). */
static void gfo_project_paraboloid(gfo_q mu, const gfo_q v[3], gfo_q *x, uint32_t *clips)
{
    const int64_t squares = (int64_t)v[0] * v[0] + (int64_t)v[1] * v[1];
    const int64_t slope = (int64_t)mu - 2 * (int64_t)v[2];
    int64_t r, lo = GFO_GAIN_ONE >> 1, hi = GFO_GAIN_ONE, g2, high, normal;
    int e = 0, i;
    if (squares <= (int64_t)mu * v[2]) {
        x[0] = v[0], x[1] = v[1], x[2] = v[2];
        return;
    }
    r = (int64_t)((uint64_t)squares / (uint64_t)mu);
    while (e < GFO_PARABOLOID_SCALES && gfo_beyond_root(r >> (2 * e + 2), slope, mu, GFO_GAIN_ONE, e + 1)) {
        ++e;
    }
    r >>= 2 * e;
    for (i = 0; i < GFO_GAIN_BITS - 1; ++i) {
        const int64_t mid = (lo + hi) >> 1;
        if (gfo_beyond_root(r, slope, mu, mid, e)) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    x[0] = gfo_shrink(v[0], hi, e);
    x[1] = gfo_shrink(v[1], hi, e);
    g2 = (hi * hi) >> GFO_GAIN_BITS;
    high = (r >> 31) * g2;
    normal = high < ((int64_t)1 << 31) ? (high << 1) + (((r & 0x7fffffff) * g2 + (GFO_GAIN_ONE >> 1)) >> GFO_GAIN_BITS)
                                       : (int64_t)GFO_Q_MAX + 1;
    x[2] = normal > GFO_Q_MAX ? gfo_clip(1, clips) : (gfo_q)normal;
}

/* One step of the dual map from z (z^ with momentum): v = [G~' z] and x = P(v) per contact, then
 * the z rows. Returns the largest |gradient| z+ - z, in LSBs. */
static uint32_t gfo_dual_step(gfo_solver *s, uint32_t *clips)
{
    const gfo_problem *p = s->problem;
    const gfo_q *weights = p->weight_xz, *const z = s->z;
    int32_t contact, i, r;
    for (contact = 0; contact < p->contacts; ++contact) {
        gfo_q v[3];
        for (i = 0; i < 3; ++i, weights += 6) {
            int64_t acc = 0;
            for (r = 0; r < 6; ++r) {
                acc += (int64_t)weights[r] * z[r];
            }
            v[i] = gfo_narrow_once(acc, clips);
        }
        if (p->model == GFO_PYRAMID_DUAL) {
            gfo_project(p, contact, v, &s->x[3 * contact], clips);
        } else {
            gfo_project_paraboloid(p->mu[contact], v, &s->x[3 * contact], clips);
        }
    }
    s->x_change = 0; /* no x integrators: the momentum's change is the duals' alone */
    return gfo_z_rows(s, 0, clips);
}

/* ---- momentum (gfo.h) ------------------------------------------------------------------------ */

/* Dual j of the state, the multipliers y first (j < n_g), then z; and its rail. dual_prev and
 * dual_hat hold the duals in the same order. */
GFO_INLINE gfo_q *gfo_dual(gfo_solver *s, int32_t j, int32_t n_g)
{
    return j < n_g ? &s->y[j] : &s->z[j - n_g];
}

GFO_INLINE gfo_q gfo_dual_rail(const gfo_solver *s, int32_t j, int32_t n_g)
{
    return j < n_g ? s->rail_y[j * s->rail_stride] : s->rail_z[(j - n_g) * s->rail_stride];
}

/* Before a momentum step: d^ = [d + beta (d - d_prev)] = [(1 + beta) d - beta d_prev] for every
 * dual, held within [-rail, rail] (gfo_hold_z: a clip or a clamp counted) and the multipliers' at
 * 0 and above; the sum is below 2^61 + 2^60 as beta < 2^29. d_prev takes d, and d and dual_hat take
 * d^ (the step runs from it); the counter counts this step. */
static void gfo_momentum_start(gfo_solver *s, uint32_t *counts)
{
    const int32_t n_g = gfo_multipliers(s->problem);
    const uint32_t k = s->since_restart < GFO_MOMENTUM_STEPS ? s->since_restart + 1 : GFO_MOMENTUM_STEPS;
    const gfo_q beta = GFO_Q_ONE - (gfo_q)((3u * (uint32_t)GFO_Q_ONE) / (k + 2u)); /* fits: F <= 29 */
    int32_t j;
    s->since_restart = k;
    for (j = 0; j < n_g + 6; ++j) {
        gfo_q *d = gfo_dual(s, j, n_g);
        const gfo_q now = *d, rail = gfo_dual_rail(s, j, n_g);
        const uint64_t t = (uint64_t)((int64_t)(GFO_Q_ONE + beta) * now - (int64_t)beta * s->dual_prev[j]) +
                           GFO_OFFSET(GFO_FRAC_BITS);
        const uint32_t w = (uint32_t)(t >> GFO_FRAC_BITS);
        gfo_q hat;
        /* within the range and the rail: the z rows' one test (gfo_step) */
        if ((uint32_t)(t >> 32) < ((uint32_t)1 << GFO_FRAC_BITS) &&
            w - (((uint32_t)1 << 31) - (uint32_t)rail) <= 2u * (uint32_t)rail) {
            hat = (gfo_q)((int64_t)w - ((int64_t)1 << 31));
        } else {
            hat = gfo_hold_z(t, rail, counts);
        }
        if (j < n_g && hat < 0) {
            hat = 0;
        }
        s->dual_prev[j] = now;
        s->dual_hat[j] = hat;
        *d = hat;
    }
}

/* a - b held within +-GFO_RESTART_CLIP */
GFO_INLINE int32_t gfo_restart_difference(gfo_q a, gfo_q b)
{
    const int64_t difference = (int64_t)a - b;
    if ((uint64_t)(difference + GFO_RESTART_CLIP) <= (uint64_t)(2 * GFO_RESTART_CLIP)) {
        return (int32_t)difference;
    }
    return difference > 0 ? (int32_t)GFO_RESTART_CLIP : -(int32_t)GFO_RESTART_CLIP;
}

/* After a momentum step: the restart test, sum_j (d+_j - d^_j)(d+_j - d_j) < 0 with both
 * differences held within +-2^25 (each term below 2^50, at most 8192 terms: no overflow); returns
 * the step's largest |change| from the state before it (x_change for the forces). */
static uint32_t gfo_momentum_end(gfo_solver *s)
{
    const int32_t n_g = gfo_multipliers(s->problem);
    int64_t sum = 0;
    uint32_t dual_largest = 0;
    int32_t j;
    for (j = 0; j < n_g + 6; ++j) {
        const gfo_q after = *gfo_dual(s, j, n_g);
        sum += (int64_t)gfo_restart_difference(after, s->dual_hat[j]) * gfo_restart_difference(after, s->dual_prev[j]);
        dual_largest = gfo_larger_change(dual_largest, s->dual_prev[j], after);
    }
    if (sum < 0 || dual_largest <= GFO_MOMENTUM_QUIET) {
        s->since_restart = 0;
    }
    return dual_largest > s->x_change ? dual_largest : s->x_change;
}

/* No momentum: d_prev = d, and the next step is the first after a restart. */
static void gfo_forget_momentum(gfo_solver *s)
{
    const int32_t n_g = gfo_multipliers(s->problem);
    int32_t j;
    for (j = 0; j < n_g + 6; ++j) {
        s->dual_prev[j] = *gfo_dual(s, j, n_g);
    }
    s->since_restart = 0;
}

/* ---- public API ----------------------------------------------------------------------------- */

static void gfo_zero_state(gfo_solver *solver)
{
    size_t i;
    for (i = 0; i < sizeof solver->x / sizeof solver->x[0]; ++i) {
        solver->x[i] = 0;
    }
    for (i = 0; i < sizeof solver->y / sizeof solver->y[0]; ++i) {
        solver->y[i] = 0;
    }
    for (i = 0; i < 6; ++i) {
        solver->z[i] = 0;
    }
}

/* The rounding offset c(F) minus step * value (exact, 2F fraction bits): the constant part of a
 * row of the map. */
static int64_t gfo_bias(gfo_q step, gfo_q value)
{
    return (int64_t)GFO_OFFSET(GFO_FRAC_BITS) - (int64_t)step * value;
}

/* |v|^2 > bound^2 for a 3-vector, exact: three squares below 2^62 each sum below 2^64. */
static int gfo_beyond(const gfo_q *v, gfo_q bound)
{
    const uint64_t size = (uint64_t)((int64_t)v[0] * v[0]) + (uint64_t)((int64_t)v[1] * v[1]) +
                          (uint64_t)((int64_t)v[2] * v[2]);
    return size > (uint64_t)((int64_t)bound * bound);
}

static void gfo_store_wrench(gfo_solver *solver, const gfo_q wrench[6])
{
    const gfo_q *envelope = solver->problem->envelope;
    int32_t i;
    const gfo_q *whiten = solver->problem->whiten;
    int32_t j;
    for (i = 0; i < 6; ++i) {
        solver->wrench[i] = wrench[i];
        if (!gfo_is_dual(solver->problem)) {
            solver->z_bias[i] = gfo_bias(solver->problem->step_z[i], wrench[i]);
            continue;
        }
        solver->z_bias[i] = (int64_t)GFO_OFFSET(GFO_FRAC_BITS); /* minus f~_i = (L^-1 f_ext)_i, exact */
        for (j = 0; j < 6; ++j) {
            solver->z_bias[i] -= (int64_t)whiten[i * 6 + j] * wrench[j];
        }
    }
    solver->outside = envelope != NULL && (gfo_beyond(wrench, envelope[0]) || gfo_beyond(&wrench[3], envelope[1]));
}

gfo_error gfo_init(gfo_solver *solver, const gfo_problem *problem)
{
    static const gfo_q no_wrench[6] = {0, 0, 0, 0, 0, 0};
    static const gfo_q format_rail = GFO_Q_MAX; /* every rail, read with stride 0, without rails */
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
    solver->rail_stride = problem->rail_z != NULL; /* both given, or rail_z alone (the dual map) */
    solver->rail_y = problem->rail_y != NULL ? problem->rail_y : &format_rail;
    solver->rail_z = problem->rail_z != NULL ? problem->rail_z : &format_rail;
    for (i = 0; i < 6; ++i) {
        const uint32_t rail = (uint32_t)solver->rail_z[i * solver->rail_stride];
        solver->z_low[i] = ((uint32_t)1 << 31) - rail;
        solver->z_span[i] = 2u * rail;
    }
    gfo_zero_state(solver);
    for (i = 0; !gfo_is_dual(problem) && i < 3 * problem->contacts; ++i) {
        solver->x_bias[i] = gfo_bias(problem->step_x[i], problem->q[i]);
    }
    gfo_store_wrench(solver, no_wrench);
    gfo_forget_momentum(solver);
    solver->ready = GFO_READY;
    return GFO_OK;
}

gfo_error gfo_reset(gfo_solver *solver)
{
    gfo_error e = gfo_check_solver(solver);
    if (e == GFO_OK) {
        gfo_zero_state(solver);
        gfo_forget_momentum(solver);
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
    gfo_forget_momentum(solver);
    return GFO_OK;
}

/* max(largest, |u_i - snapshot_i|) over `count` signals, storing u as the new snapshot. */
static uint32_t gfo_swap(const gfo_q *u, gfo_q *snapshot, int32_t count, uint32_t largest)
{
    int32_t i;
    for (i = 0; i < count; ++i) {
        largest = gfo_larger_change(largest, snapshot[i], u[i]);
        snapshot[i] = u[i];
    }
    return largest;
}

/* The cycle rule (b) of gfo_run after a step whose largest change was above the tolerance but
 * within the cycle limit; *age counts the steps since the snapshot (0: none). Every other such step
 * compares the state u = (x, y, z) with the snapshot two steps back and stores u as the new one.
 * Out of line: it only runs near convergence. */
GFO_OUT_OF_LINE int gfo_cycled(gfo_solver *s, uint32_t tolerance, uint32_t *age)
{
    const int32_t n = 3 * s->problem->contacts, n_g = gfo_multipliers(s->problem);
    uint32_t largest;
    if (*age != 0 && ++*age < 3) {
        return 0;
    }
    largest = gfo_swap(s->x, s->snapshot, n, 0);
    largest = gfo_swap(s->y, s->snapshot + n, n_g, largest);
    largest = gfo_swap(s->z, s->snapshot + n + n_g, 6, largest);
    if (*age == 0) {
        *age = 1;
        return 0;
    }
    *age = 1;
    return largest <= tolerance;
}

gfo_error gfo_run(gfo_solver *solver, uint32_t max_steps, int32_t tolerance, gfo_info *info)
{
    gfo_error e = gfo_check_solver(solver);
    const uint32_t tol = (uint32_t)tolerance, cycle_limit = tol <= UINT32_MAX / GFO_CYCLE_FACTOR
                                                                  ? GFO_CYCLE_FACTOR * tol
                                                                  : UINT32_MAX;
    uint32_t steps = 0, counts[2] = {0, 0}, residual = 0, age = 0, clamps_before = 0;
    gfo_status status = GFO_MAX_STEPS;
    int32_t momentum, dual;
    if (e != GFO_OK) {
        return e;
    }
    momentum = solver->problem->momentum;
    dual = gfo_is_dual(solver->problem);
    if (max_steps < 1) {
        return GFO_ERR_MAX_STEPS;
    }
    if (tolerance < 0) {
        return GFO_ERR_TOLERANCE;
    }
    /* age: steps since the snapshot (0: none); see gfo_run's rule (b) in gfo.h */
    while (steps < max_steps) {
        clamps_before = counts[1];
        if (momentum) {
            gfo_momentum_start(solver, counts);
        }
        residual = dual ? gfo_dual_step(solver, counts) : gfo_step(solver, counts);
        if (momentum) {
            const uint32_t change = gfo_momentum_end(solver);
            /* the dual map's change is its gradient z+ - z^ and its step z+ - z, whichever is larger */
            residual = dual && residual > change ? residual : change;
        }
        ++steps;
        if (residual <= tol) {
            status = GFO_CONVERGED;
            break;
        }
        if (residual > cycle_limit) {
            age = 0;
        } else if (gfo_cycled(solver, tol, &age)) {
            status = GFO_CONVERGED;
            break;
        }
    }
    if (counts[0] > 0 || counts[1] != clamps_before) { /* a clip, or a rail held a signal in the last step */
        status = GFO_SATURATED;
    }
    if (solver->outside) {
        status = GFO_OUTSIDE_ENVELOPE;
    }
    if (info != NULL) {
        info->status = status;
        info->steps = steps;
        info->saturations = counts[0];
        info->last_residual = residual;
        info->clamps = counts[1];
    }
    return GFO_OK;
}

/* The checks of a call that copies `length` values between a buffer and an initialised solver: the
 * forces x (3m values) or the whole state (x, y, z: 3m + m K + 6). */
static gfo_error gfo_check_copy(const gfo_solver *solver, const gfo_q *buffer, size_t length, int whole_state)
{
    gfo_error e = gfo_check_solver(solver);
    size_t expected;
    if (e != GFO_OK) {
        return e;
    }
    if (buffer == NULL) {
        return GFO_ERR_NULL;
    }
    expected = (size_t)(3 * solver->problem->contacts);
    if (whole_state) {
        expected += (size_t)gfo_multipliers(solver->problem) + 6;
    }
    return length == expected ? GFO_OK : GFO_ERR_SIZE;
}

gfo_error gfo_get_forces(const gfo_solver *solver, gfo_q *forces, size_t length)
{
    gfo_error e = gfo_check_copy(solver, forces, length, 0);
    size_t i;
    for (i = 0; e == GFO_OK && i < length; ++i) {
        forces[i] = solver->x[i];
    }
    return e;
}

gfo_error gfo_get_state(const gfo_solver *solver, gfo_q *state, size_t length)
{
    gfo_error e = gfo_check_copy(solver, state, length, 1);
    size_t i, n, n_g;
    if (e != GFO_OK) {
        return e;
    }
    n = (size_t)(3 * solver->problem->contacts);
    n_g = length - n - 6;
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
    gfo_error e = gfo_check_copy(solver, state, length, 1);
    size_t i, n, n_g;
    if (e != GFO_OK) {
        return e;
    }
    n = (size_t)(3 * solver->problem->contacts);
    n_g = length - n - 6;
    for (i = 0; i < length; ++i) {
        if (i >= n && i < n + n_g && state[i] < 0) {
            return GFO_ERR_MULTIPLIER;
        }
        if (state[i] < -GFO_Q_MAX) {
            return GFO_ERR_RANGE; /* -2^31: outside the symmetric signal range */
        }
        if ((i >= n && i < n + n_g && state[i] > solver->rail_y[(i - n) * (size_t)solver->rail_stride]) ||
            (i >= n + n_g && gfo_abs64(state[i]) > solver->rail_z[(i - n - n_g) * (size_t)solver->rail_stride])) {
            return GFO_ERR_RANGE; /* beyond its rail */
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
    gfo_forget_momentum(solver);
    return GFO_OK;
}

int32_t gfo_frac_bits(void)
{
    return GFO_FRAC_BITS;
}
