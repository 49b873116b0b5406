/*
 * fuzz_gfo.c - libFuzzer harness of the gfo core, under AddressSanitizer and
 * UndefinedBehaviorSanitizer (make -C firmware_c fuzz).
 *
 * Each input is read as a small problem (1 to 4 contacts, paraboloid, pyramid with 3 to 8 facets or
 * the pyramid's dual map, dense or diagonal Q, rails and envelope or not, momentum or not), every constant a 32-bit word of a
 * magnitude the input also chooses, a state, a wrench, a tolerance and a number of steps. The
 * harness calls gfo_init (which may refuse: every error must be a gfo_error code), then runs the
 * core one step at a time and checks each step bit for bit against a model written here from
 * gfo.h's description of the map alone, in __int128 arithmetic (no 64-bit trick of gfo.c is
 * reused: every sum is formed exactly, every rounding is a floor division): the state, the
 * saturation and clamp counts, the residual and the status. A difference aborts.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "gfo.h"

#define FZ_N (3 * GFO_MAX_CONTACTS)
#define FZ_NG (GFO_MAX_CONTACTS * GFO_MAX_FACETS)

typedef __int128 wide;

typedef struct {
    const uint8_t *data;
    size_t size;
} fz_reader;

static uint32_t fz_byte(fz_reader *r)
{
    if (r->size == 0) {
        return 0;
    }
    --r->size;
    return *r->data++;
}

/* A 32-bit value of a magnitude the input chooses (up to 2^bits), never -2^31. */
static gfo_q fz_value(fz_reader *r)
{
    const uint32_t bits = fz_byte(r) % 32u;
    uint32_t raw = fz_byte(r) | fz_byte(r) << 8 | fz_byte(r) << 16 | fz_byte(r) << 24;
    int64_t v = (int64_t)(raw & (bits == 31 ? 0x7fffffffu : ((1u << bits) - 1u)));
    return (gfo_q)((fz_byte(r) & 1u) ? -v : v);
}

static gfo_q fz_positive(fz_reader *r, gfo_q largest)
{
    gfo_q v = fz_value(r);
    v = v < 0 ? -v : v;
    return v == 0 ? 1 : (v > largest ? largest : v);
}

/* ---- the independent model ---------------------------------------------------------------- */

typedef struct {
    uint32_t clips, clamps;
} fz_counts;

/* floor(v / 2^k + 1/2), saturated to [-GFO_Q_MAX, GFO_Q_MAX] with the clip counted. */
static wide fz_narrow(wide v, int k, fz_counts *c)
{
    const wide scale = (wide)1 << k, shifted = v + scale / 2;
    wide q = shifted / scale;
    if (shifted % scale != 0 && shifted < 0) {
        q -= 1; /* C division truncates: floor for negatives */
    }
    if (q > GFO_Q_MAX || q < -GFO_Q_MAX) {
        ++c->clips;
        return q > 0 ? GFO_Q_MAX : -GFO_Q_MAX;
    }
    return q;
}

typedef struct {
    wide x[FZ_N], y[FZ_NG], z[6];
} fz_state;

/* One step of the plain map as gfo.h states it. */
static void fz_step(const gfo_problem *p, const gfo_q wrench[6], fz_state *s, fz_counts *c)
{
    const int m = p->contacts, k = p->facets, n = 3 * m, n_g = m * k, F = GFO_FRAC_BITS;
    fz_state next;
    int i, j, r;
    for (i = 0; i < n; ++i) {
        const int contact = i / 3, row = i % 3;
        wide acc = -(wide)p->step_x[i] * p->q[i];
        for (j = 0; j < n; ++j) {
            if (p->q_diagonal) {
                acc += j == i ? (wide)p->weight_xx[i] * s->x[i] : 0;
            } else {
                acc += (wide)p->weight_xx[i * n + j] * s->x[j];
            }
        }
        for (r = 0; r < 6; ++r) {
            acc += (wide)p->weight_xz[i * 6 + r] * s->z[r];
        }
        if (p->model == GFO_PARABOLOID) {
            const wide y = s->y[contact];
            if (row < 2) {
                acc -= fz_narrow(s->x[i] * y, F - 1, c) * p->step_x[i]; /* 2 x_t y, rounded */
            } else {
                acc += (wide)p->step_mu[contact] * y;
            }
        } else {
            wide sum = 0;
            for (j = 0; j < k; ++j) {
                const wide y = s->y[contact * k + j];
                sum += row == 0 ? p->facet_cos[j] * y : row == 1 ? p->facet_sin[j] * y : y;
            }
            if (row < 2) {
                acc -= fz_narrow(sum, F, c) * p->step_x[i];
            } else {
                acc += (wide)p->step_mu[contact] * sum;
            }
        }
        next.x[i] = fz_narrow(acc, F, c);
    }
    for (i = 0; i < n_g; ++i) {
        const int contact = i / k, facet = i % k;
        const wide *x = &next.x[3 * contact], rail = p->rail_y != NULL ? p->rail_y[i] : GFO_Q_MAX;
        wide g, target;
        if (p->model == GFO_PARABOLOID) {
            g = fz_narrow(x[0] * x[0] + x[1] * x[1] - (wide)p->mu[contact] * x[2], F, c);
        } else {
            g = fz_narrow(p->facet_cos[facet] * x[0] + p->facet_sin[facet] * x[1] - (wide)p->mu[contact] * x[2], F, c);
        }
        target = s->y[i] + g;
        target = target < 0 ? 0 : target;
        if (target > rail) {
            if (rail == GFO_Q_MAX) {
                ++c->clips;
            } else {
                ++c->clamps;
            }
            target = rail;
        }
        next.y[i] = s->y[i] + fz_narrow((wide)p->step_y[i] * (target - s->y[i]), F, c);
    }
    for (r = 0; r < 6; ++r) {
        const wide rail = p->rail_z != NULL ? p->rail_z[r] : GFO_Q_MAX;
        wide acc = s->z[r] * ((wide)1 << F) - (wide)p->step_z[r] * wrench[r];
        for (j = 0; j < n; ++j) {
            acc += (wide)p->weight_zx[r * n + j] * next.x[j];
        }
        next.z[r] = fz_narrow(acc, F, c);
        if (next.z[r] > rail || next.z[r] < -rail) {
            ++c->clamps;
            next.z[r] = next.z[r] > 0 ? rail : -rail;
        }
    }
    *s = next;
}

/* The dual map's projection of v onto one contact's pyramid, by the rule gfo.h and gfo.c's
 * gfo_project state: facet j of largest cos_j v1 + sin_j v2 (the first on a tie); v when that is
 * at most c v3; else the side k (j + 1 when its value is at least j - 1's), the plane point
 * p = [v 2^F - s n_j] with s = [[d_j - c v3] gain_f], n_j = (cos_j, sin_j, -c), kept when
 * cos_k p1 + sin_k p2 - c p3 <= 0; else the edge e between j and k (e = j or j - 1):
 * a = [mu [cos_e v1 + sin_e v2] + v3 2^F], along = a > 0 ? [a gain_e] : 0, u = [along mu],
 * x = ([u cos_e], [u sin_e], along). Every [.] one rounding half up of an exact value. */
static void fz_project(const gfo_problem *p, int contact, const wide v[3], wide x[3], fz_counts *c)
{
    const int k = p->facets, F = GFO_FRAC_BITS;
    const wide one = (wide)1 << F, cc = p->mu[contact], mu = p->edge_mu[contact];
    wide d[GFO_MAX_FACETS], best, scaled, plane[3], along;
    int i, j = 0, side, edge;
    for (i = 0; i < k; ++i) {
        d[i] = p->facet_cos[i] * v[0] + p->facet_sin[i] * v[1];
        j = d[i] > d[j] ? i : j;
    }
    best = d[j] - cc * v[2];
    if (best <= 0) {
        x[0] = v[0], x[1] = v[1], x[2] = v[2];
        return;
    }
    side = d[(j + 1) % k] >= d[(j + k - 1) % k] ? (j + 1) % k : (j + k - 1) % k;
    scaled = fz_narrow(fz_narrow(best, F, c) * p->facet_gain[contact], F, c);
    plane[0] = fz_narrow(v[0] * one - scaled * p->facet_cos[j], F, c);
    plane[1] = fz_narrow(v[1] * one - scaled * p->facet_sin[j], F, c);
    plane[2] = fz_narrow(v[2] * one + scaled * cc, F, c);
    if (p->facet_cos[side] * plane[0] + p->facet_sin[side] * plane[1] - cc * plane[2] <= 0) {
        x[0] = plane[0], x[1] = plane[1], x[2] = plane[2];
        return;
    }
    edge = side == (j + 1) % k ? j : (j + k - 1) % k;
    along = fz_narrow(mu * fz_narrow(p->edge_cos[edge] * v[0] + p->edge_sin[edge] * v[1], F, c) + v[2] * one, F, c);
    along = along > 0 ? fz_narrow(along * p->edge_gain[contact], F, c) : 0;
    scaled = fz_narrow(along * mu, F, c);
    x[0] = fz_narrow(scaled * p->edge_cos[edge], F, c);
    x[1] = fz_narrow(scaled * p->edge_sin[edge], F, c);
    x[2] = along;
}

/* The paraboloid's test at g = gain 2^-(30 + e) (gfo.h, "The paraboloid's dual map"), in 128 bits:
 * true when need = mu 2^30 - trunc((mu - 2 s) gain / 2^e) <= 0, when (r >> 31) g3 reaches 2^31
 * (gfo.c's rule: g is then beyond the root), or when 2 r g3 >= need 2^e, exactly. */
static int fz_beyond(wide r, wide slope, wide mu, wide gain, int e)
{
    const wide g3 = (((gain * gain) >> 30) * gain) >> 30, product = slope * gain;
    const wide need = (mu << 30) - (product < 0 ? -((-product) >> e) : product >> e);
    return need <= 0 || (r >> 31) * g3 >= ((wide)1 << 31) || 2 * r * g3 >= need * ((wide)1 << e);
}

/* x = the nearest point of |t|^2 <= mu n as gfo.h states it: v inside kept; else R = |w|^2 / mu,
 * the largest scale e <= GFO_PARABOLOID_SCALES with the test true at g = 2^-e, 29 halvings of the
 * gain in [2^29, 2^30] (hi kept true), t = |w| hi / 2^(30 + e) rounded half away from zero with w's
 * sign, n = (r [hi^2 / 2^30] + 2^29) / 2^30 rounded as gfo.c forms it, clipped at the range. */
static void fz_paraboloid(wide mu, const wide v[3], wide x[3], fz_counts *c)
{
    const wide squares = v[0] * v[0] + v[1] * v[1], slope = mu - 2 * v[2];
    wide r, lo = (wide)1 << 29, hi = (wide)1 << 30, g2, normal;
    int e = 0, i;
    if (squares <= mu * v[2]) {
        x[0] = v[0], x[1] = v[1], x[2] = v[2];
        return;
    }
    r = squares / mu;
    while (e < GFO_PARABOLOID_SCALES && fz_beyond(r >> (2 * e + 2), slope, mu, (wide)1 << 30, e + 1)) {
        ++e;
    }
    r >>= 2 * e;
    for (i = 0; i < 29; ++i) {
        const wide mid = (lo + hi) / 2;
        if (fz_beyond(r, slope, mu, mid, e)) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    for (i = 0; i < 2; ++i) {
        const wide size = ((v[i] < 0 ? -v[i] : v[i]) * hi + ((wide)1 << (29 + e))) >> (30 + e);
        x[i] = v[i] < 0 ? -size : size;
    }
    g2 = (hi * hi) >> 30;
    normal = 2 * (r >> 31) * g2 + (((r & 0x7fffffff) * g2 + ((wide)1 << 29)) >> 30);
    if (normal > GFO_Q_MAX) {
        ++c->clips;
        normal = GFO_Q_MAX;
    }
    x[2] = normal;
}

/* One step of the dual map (gfo.h, "The dual map") from z (z^ with momentum): v = [G~' z], x = P(v),
 * z+ = [z 2^F + Wzx x - L^-1 f_ext] held at rail_z. */
static void fz_dual_step(const gfo_problem *p, const gfo_q wrench[6], fz_state *s, fz_counts *c)
{
    const int m = p->contacts, n = 3 * m, F = GFO_FRAC_BITS;
    int i, j, r;
    for (i = 0; i < m; ++i) {
        wide v[3];
        for (j = 0; j < 3; ++j) {
            wide acc = 0;
            for (r = 0; r < 6; ++r) {
                acc += (wide)p->weight_xz[(3 * i + j) * 6 + r] * s->z[r];
            }
            v[j] = fz_narrow(acc, F, c);
        }
        if (p->model == GFO_PYRAMID_DUAL) {
            fz_project(p, i, v, &s->x[3 * i], c);
        } else {
            fz_paraboloid(p->mu[i], v, &s->x[3 * i], c);
        }
    }
    for (r = 0; r < 6; ++r) {
        const wide rail = p->rail_z != NULL ? p->rail_z[r] : GFO_Q_MAX;
        wide acc = s->z[r] * ((wide)1 << F);
        for (j = 0; j < n; ++j) {
            acc += (wide)p->weight_zx[r * n + j] * s->x[j];
        }
        for (j = 0; j < 6; ++j) {
            acc -= (wide)p->whiten[r * 6 + j] * wrench[j];
        }
        s->z[r] = fz_narrow(acc, F, c);
        if (s->z[r] > rail || s->z[r] < -rail) {
            ++c->clamps;
            s->z[r] = s->z[r] > 0 ? rail : -rail;
        }
    }
}

/* The dual map's change: the larger of |z+ - z^| and |z+ - z| over the six z (gfo.h). */
static wide fz_dual_change(const fz_state *before, const wide *hat, const fz_state *after)
{
    wide largest = 0;
    int r;
    for (r = 0; r < 6; ++r) {
        const wide a = after->z[r] - before->z[r], b = after->z[r] - hat[r];
        const wide change = a > 0 ? a : -a, gradient = b > 0 ? b : -b;
        largest = change > largest ? change : largest;
        largest = gradient > largest ? gradient : largest;
    }
    return largest;
}

/* Momentum (gfo.h): the delay elements, the counter, and the extrapolated duals of the step. */
typedef struct {
    wide prev[FZ_NG + 6], hat[FZ_NG + 6];
    uint32_t since_restart;
} fz_momentum;

static wide *fz_dual(fz_state *s, int j, int n_g)
{
    return j < n_g ? &s->y[j] : &s->z[j - n_g];
}

/* d^ = [d + beta (d - d_prev)] within [-rail, rail] (and y^ >= 0); d_prev takes d, d takes d^. */
static void fz_extrapolate(const gfo_problem *p, fz_state *s, fz_momentum *mo, fz_counts *c)
{
    const int n_g = p->model == GFO_PYRAMID_DUAL ? 0 : p->contacts * p->facets;
    const wide one = (wide)1 << GFO_FRAC_BITS;
    const uint32_t k = mo->since_restart + 1 < GFO_MOMENTUM_STEPS ? mo->since_restart + 1 : GFO_MOMENTUM_STEPS;
    const wide beta = one - (3 * one) / (k + 2); /* both positive: the quotient is the floor */
    int j;
    mo->since_restart = k;
    for (j = 0; j < n_g + 6; ++j) {
        wide *d = fz_dual(s, j, n_g);
        const wide rail = j < n_g ? (p->rail_y != NULL ? p->rail_y[j] : GFO_Q_MAX)
                                  : (p->rail_z != NULL ? p->rail_z[j - n_g] : GFO_Q_MAX);
        wide hat = fz_narrow(*d * one + beta * (*d - mo->prev[j]), GFO_FRAC_BITS, c);
        if (hat > rail || hat < -rail) {
            ++c->clamps;
            hat = hat > 0 ? rail : -rail;
        }
        hat = j < n_g && hat < 0 ? 0 : hat;
        mo->prev[j] = *d;
        mo->hat[j] = hat;
        *d = hat;
    }
}

static wide fz_clip(wide difference)
{
    const wide clip = GFO_RESTART_CLIP;
    return difference > clip ? clip : (difference < -clip ? -clip : difference);
}

/* The restart test after the step: sum_j c(d+ - d^) c(d+ - d) < 0, or no |d+ - d| above
 * GFO_MOMENTUM_QUIET, sets the counter to 0. */
static void fz_restart(const gfo_problem *p, fz_state *s, fz_momentum *mo)
{
    const int n_g = p->model == GFO_PYRAMID_DUAL ? 0 : p->contacts * p->facets;
    wide sum = 0, largest = 0;
    int j;
    for (j = 0; j < n_g + 6; ++j) {
        const wide after = *fz_dual(s, j, n_g);
        const wide moved = after > mo->prev[j] ? after - mo->prev[j] : mo->prev[j] - after;
        sum += fz_clip(after - mo->hat[j]) * fz_clip(after - mo->prev[j]);
        largest = moved > largest ? moved : largest;
    }
    if (sum < 0 || largest <= (wide)GFO_MOMENTUM_QUIET) {
        mo->since_restart = 0;
    }
}

/* The largest |change| of a signal between two states. */
static wide fz_change(const fz_state *before, const fz_state *after, int n, int n_g)
{
    wide largest = 0;
    int i;
    for (i = 0; i < n + n_g + 6; ++i) {
        const wide b = i < n ? before->x[i] : i < n + n_g ? before->y[i - n] : before->z[i - n - n_g];
        const wide a = i < n ? after->x[i] : i < n + n_g ? after->y[i - n] : after->z[i - n - n_g];
        const wide change = a > b ? a - b : b - a;
        largest = change > largest ? change : largest;
    }
    return largest;
}

static int fz_outside(const gfo_q *part, gfo_q bound)
{
    const wide size = (wide)part[0] * part[0] + (wide)part[1] * part[1] + (wide)part[2] * part[2];
    return size > (wide)bound * bound;
}

/* ---- the harness -------------------------------------------------------------------------- */

static gfo_q weight_xx[FZ_N * FZ_N], q[FZ_N], weight_xz[FZ_N * 6], weight_zx[6 * FZ_N], mu[GFO_MAX_CONTACTS],
    step_mu[GFO_MAX_CONTACTS], facet_cos[GFO_MAX_FACETS], facet_sin[GFO_MAX_FACETS], step_x[FZ_N], step_y[FZ_NG],
    step_z[6], rail_y[FZ_NG], rail_z[6], envelope[2], whiten[36], edge_cos[GFO_MAX_FACETS],
    edge_sin[GFO_MAX_FACETS], edge_mu[GFO_MAX_CONTACTS], facet_gain[GFO_MAX_CONTACTS], edge_gain[GFO_MAX_CONTACTS];
static gfo_solver solver;

static void fz_fill(fz_reader *r, gfo_q *values, int count)
{
    int i;
    for (i = 0; i < count; ++i) {
        values[i] = fz_value(r);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_reader r = {data, size};
    gfo_problem p;
    gfo_q state[GFO_STATE_MAX], wrench[6], got[GFO_STATE_MAX];
    fz_state model, before;
    fz_momentum memory;
    const uint32_t flags = fz_byte(&r);
    int i, n, n_g, steps, outside, dual;
    int32_t tolerance;
    gfo_error e;

    memset(&p, 0, sizeof p);
    p.model = (flags & 32u) ? ((flags & 1u) ? GFO_PARABOLOID_DUAL : GFO_PYRAMID_DUAL)
                            : (flags & 1u) ? GFO_PYRAMID : GFO_PARABOLOID;
    dual = p.model == GFO_PYRAMID_DUAL || p.model == GFO_PARABOLOID_DUAL;
    p.contacts = 1 + (int32_t)(fz_byte(&r) % GFO_MAX_CONTACTS);
    p.facets = p.model == GFO_PARABOLOID ? 1 : p.model == GFO_PARABOLOID_DUAL ? 0
                                         : 3 + (int32_t)(fz_byte(&r) % (GFO_MAX_FACETS - 2));
    p.q_diagonal = (flags & 2u) != 0;
    n = 3 * p.contacts;
    n_g = dual ? 0 : p.contacts * p.facets;
    fz_fill(&r, weight_xx, p.q_diagonal ? n : n * n);
    fz_fill(&r, q, n);
    fz_fill(&r, weight_xz, n * 6);
    fz_fill(&r, weight_zx, 6 * n);
    fz_fill(&r, mu, p.contacts);
    fz_fill(&r, step_mu, p.contacts);
    fz_fill(&r, facet_cos, p.facets);
    fz_fill(&r, facet_sin, p.facets);
    fz_fill(&r, whiten, 36);
    fz_fill(&r, edge_cos, p.facets);
    fz_fill(&r, edge_sin, p.facets);
    for (i = 0; i < p.contacts; ++i) { /* the dual map's: mostly accepted (mu >= 0, gains in (0, 1]) */
        edge_mu[i] = fz_positive(&r, GFO_Q_MAX);
        facet_gain[i] = fz_positive(&r, GFO_Q_ONE);
        edge_gain[i] = fz_positive(&r, GFO_Q_ONE);
        mu[i] = dual && mu[i] < 0 ? -mu[i] : mu[i];
        mu[i] = p.model == GFO_PARABOLOID_DUAL && mu[i] == 0 ? 1 : mu[i]; /* >= 1 LSB: mostly accepted */
    }
    for (i = 0; i < n; ++i) {
        step_x[i] = fz_positive(&r, GFO_Q_MAX);
    }
    for (i = 0; i < n_g; ++i) {
        step_y[i] = fz_positive(&r, GFO_Q_ONE);
        rail_y[i] = fz_positive(&r, GFO_Q_MAX);
    }
    for (i = 0; i < 6; ++i) {
        step_z[i] = fz_positive(&r, GFO_Q_MAX);
        rail_z[i] = fz_positive(&r, GFO_Q_MAX);
    }
    envelope[0] = fz_positive(&r, GFO_Q_MAX);
    envelope[1] = fz_positive(&r, GFO_Q_MAX);
    p.weight_xx = weight_xx;
    p.q = q;
    p.weight_xz = weight_xz;
    p.weight_zx = weight_zx;
    p.mu = mu;
    p.step_mu = step_mu;
    p.facet_cos = facet_cos;
    p.facet_sin = facet_sin;
    p.step_x = step_x;
    p.step_y = step_y;
    p.step_z = step_z;
    p.whiten = whiten;
    p.edge_cos = edge_cos;
    p.edge_sin = edge_sin;
    p.edge_mu = edge_mu;
    p.facet_gain = facet_gain;
    p.edge_gain = edge_gain;
    p.rail_y = (flags & 4u) && !dual ? rail_y : NULL;
    p.rail_z = (flags & 4u) ? rail_z : NULL;
    p.envelope = (flags & 8u) ? envelope : NULL;
    p.momentum = (flags & 16u) != 0;

    e = gfo_init(&solver, &p);
    if (e != GFO_OK) {
        if (e > GFO_ERR_NULL || e < GFO_ERR_FRICTION) {
            abort(); /* not a gfo_error code */
        }
        return 0;
    }
    fz_fill(&r, wrench, 6);
    fz_fill(&r, state, n + n_g + 6);
    for (i = n; i < n + n_g; ++i) {
        state[i] = state[i] < 0 ? -state[i] : state[i];
        if (p.rail_y != NULL && state[i] > rail_y[i - n]) {
            state[i] = rail_y[i - n];
        }
    }
    for (i = 0; p.rail_z != NULL && i < 6; ++i) {
        gfo_q *v = &state[n + n_g + i];
        *v = *v > rail_z[i] ? rail_z[i] : (*v < -rail_z[i] ? -rail_z[i] : *v);
    }
    if (gfo_set_wrench(&solver, wrench) != GFO_OK || gfo_set_state(&solver, state, (size_t)(n + n_g + 6)) != GFO_OK) {
        abort();
    }
    for (i = 0; i < n; ++i) {
        model.x[i] = state[i];
    }
    for (i = 0; i < n_g; ++i) {
        model.y[i] = state[n + i];
    }
    for (i = 0; i < 6; ++i) {
        model.z[i] = state[n + n_g + i];
    }
    for (i = 0; i < n_g + 6; ++i) { /* gfo_set_state forgets the momentum */
        memory.prev[i] = state[n + i];
    }
    memory.since_restart = 0;
    outside = p.envelope != NULL && (fz_outside(wrench, envelope[0]) || fz_outside(&wrench[3], envelope[1]));
    tolerance = (int32_t)(fz_byte(&r) % 8u);
    steps = 2 + (int)(fz_byte(&r) % 15u); /* two at least: the second step extrapolates */
    for (; steps > 0; --steps) {
        fz_counts counts = {0, 0};
        gfo_info info;
        wide residual, hat[6];
        gfo_status status;
        before = model;
        if (p.momentum) {
            fz_extrapolate(&p, &model, &memory, &counts);
        }
        for (i = 0; i < 6; ++i) {
            hat[i] = model.z[i];
        }
        if (dual) {
            fz_dual_step(&p, wrench, &model, &counts);
        } else {
            fz_step(&p, wrench, &model, &counts);
        }
        if (p.momentum) {
            fz_restart(&p, &model, &memory);
        }
        /* from the state before the step, not d^; the dual map's also from z^ */
        residual = dual ? fz_dual_change(&before, hat, &model) : fz_change(&before, &model, n, n_g);
        status = residual <= tolerance ? GFO_CONVERGED : GFO_MAX_STEPS;
        if (counts.clips > 0 || counts.clamps > 0) {
            status = GFO_SATURATED;
        }
        if (outside) {
            status = GFO_OUTSIDE_ENVELOPE;
        }
        if (gfo_run(&solver, 1, tolerance, &info) != GFO_OK || gfo_get_state(&solver, got, (size_t)(n + n_g + 6)) != GFO_OK) {
            abort();
        }
        if (info.saturations != counts.clips || info.clamps != counts.clamps || (wide)info.last_residual != residual ||
            info.status != status || info.steps != 1) {
            abort();
        }
        for (i = 0; i < n + n_g + 6; ++i) {
            const wide expected = i < n ? model.x[i] : i < n + n_g ? model.y[i - n] : model.z[i - n - n_g];
            if ((wide)got[i] != expected) {
                abort();
            }
        }
    }
    return 0;
}
