/*
 * Unit tests of the gfo core: the fixed-point helpers on edge values (the static helpers are
 * reached by including the source), every entry point's argument checks, and small problems with
 * hand-derived answers. Expected values are written from the definitions, not from the code.
 * Exit status 0 when every check passes; each failure is printed with its line.
 */
#include <stdio.h>

#include "../src/gfo.c"
#include "../src/gfo_messages.c"

static int failures = 0;
static int checks = 0;

#define CHECK(cond)                                                      \
    do {                                                                 \
        ++checks;                                                        \
        if (!(cond)) {                                                   \
            ++failures;                                                  \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);      \
        }                                                                \
    } while (0)

#define ONE ((int64_t)GFO_Q_ONE)

static void test_round_narrow(void)
{
    uint32_t clips = 0;
    /* floor(v / 2 + 1/2): halves go up, for negative values too */
    CHECK(gfo_round_narrow(1, 1, &clips) == 1);   /*  0.5 ->  1 */
    CHECK(gfo_round_narrow(-1, 1, &clips) == 0);  /* -0.5 ->  0 */
    CHECK(gfo_round_narrow(3, 1, &clips) == 2);   /*  1.5 ->  2 */
    CHECK(gfo_round_narrow(-3, 1, &clips) == -1); /* -1.5 -> -1 */
    CHECK(gfo_round_narrow(-2, 1, &clips) == -1);
    CHECK(gfo_round_narrow(0, 1, &clips) == 0);
    CHECK(gfo_round_narrow(5, 2, &clips) == 1);   /*  1.25 ->  1 */
    CHECK(gfo_round_narrow(-5, 2, &clips) == -1); /* -1.25 -> -1 */
    CHECK(gfo_round_narrow(-6, 2, &clips) == -1); /* -1.5  -> -1 */
    CHECK(gfo_round_narrow(-7, 2, &clips) == -2); /* -1.75 -> -2 */
    CHECK(clips == 0);
    /* the ends of the range: (2^31 - 1) 2^k - 2^(k-1) is the largest v that rounds to 2^31 - 1,
     * -(2^31 - 1) 2^k - 2^(k-1) the smallest that rounds to -(2^31 - 1) */
    CHECK(gfo_round_narrow((int64_t)GFO_Q_MAX * 1024 + 511, 10, &clips) == GFO_Q_MAX && clips == 0);
    CHECK(gfo_round_narrow((int64_t)GFO_Q_MAX * 1024 + 512, 10, &clips) == GFO_Q_MAX && clips == 1);
    CHECK(gfo_round_narrow(-(int64_t)GFO_Q_MAX * 1024 - 512, 10, &clips) == -GFO_Q_MAX && clips == 1);
    CHECK(gfo_round_narrow(-(int64_t)GFO_Q_MAX * 1024 - 513, 10, &clips) == -GFO_Q_MAX && clips == 2);
    /* the extremes the accumulators can reach, at the largest shift used (F) */
    CHECK(gfo_round_narrow((int64_t)1 << 62, GFO_FRAC_BITS, &clips) == GFO_Q_MAX && clips == 3);
    CHECK(gfo_round_narrow(-((int64_t)1 << 62), GFO_FRAC_BITS, &clips) == -GFO_Q_MAX && clips == 4);
    CHECK(gfo_round_narrow((int64_t)3 << (GFO_FRAC_BITS - 1), GFO_FRAC_BITS, &clips) == 2); /*  1.5 ->  2 */
    CHECK(gfo_round_narrow(-((int64_t)3 << (GFO_FRAC_BITS - 1)), GFO_FRAC_BITS, &clips) == -1);
    CHECK(clips == 4);
    clips = UINT32_MAX; /* the counter stops, it does not wrap */
    (void)gfo_round_narrow((int64_t)1 << 62, 1, &clips);
    CHECK(clips == UINT32_MAX);
}

static void test_change_and_mul(void)
{
    uint32_t clips = 0;
    /* |after - before| needs all 32 bits unsigned: from one end of the range to the other */
    CHECK(gfo_larger_change(0, GFO_Q_MAX, -GFO_Q_MAX) == 2u * (uint32_t)GFO_Q_MAX);
    CHECK(gfo_larger_change(0, -GFO_Q_MAX, GFO_Q_MAX) == 2u * (uint32_t)GFO_Q_MAX);
    CHECK(gfo_larger_change(0, -7, -3) == 4 && gfo_larger_change(0, 3, -2) == 5);
    CHECK(gfo_larger_change(9, 3, -2) == 9 && gfo_larger_change(5, 4, 4) == 5);

    clips = 0;
    CHECK(gfo_mul((gfo_q)(3 * ONE / 2), (gfo_q)(2 * ONE), &clips) == 3 * ONE); /* 1.5 * 2 = 3 */
    CHECK(gfo_mul((gfo_q)(-ONE / 2), (gfo_q)(ONE / 2), &clips) == -ONE / 4);
    CHECK(gfo_mul(1, (gfo_q)(ONE / 2), &clips) == 1);   /*  half an LSB rounds up to 1 LSB */
    CHECK(gfo_mul(-1, (gfo_q)(ONE / 2), &clips) == 0);  /* -half an LSB rounds up to 0 */
    CHECK(gfo_mul(-3, (gfo_q)(ONE / 2), &clips) == -1); /* -1.5 LSB -> -1 LSB */
    CHECK(clips == 0);
    CHECK(gfo_mul(GFO_Q_MAX, GFO_Q_MAX, &clips) == GFO_Q_MAX && clips == 1);
    CHECK(gfo_mul(GFO_Q_MAX, -GFO_Q_MAX, &clips) == -GFO_Q_MAX && clips == 2);
    CHECK(gfo_mul(GFO_Q_MAX, (gfo_q)ONE, &clips) == GFO_Q_MAX && clips == 2); /* times 1: exact */
}

/* One contact at the origin with inward normal +z and frame R = I: G = [I; 0] (the torque rows
 * are zero), Q = I, q = 0, mu = 1/2, with the steps hx = hz = 1/2, hy = 1 folded in by hand:
 * Wxx = I - hx Q = I/2, Wxz = hx G' = [I/2, 0], Wzx = -hz G = -[I/2; 0], hx mu = 1/4. Its constants fit every format up
 * to GFO_FRAC_BITS = 28. Under f_ext = (0, 0, -w, 0, 0, 0) the only balancing force is
 * x = (0, 0, w), and it is the optimum for any mu > 0 (no tangential force is needed). */
typedef struct {
    gfo_q weight_xx[3], q[3], weight_xz[18], weight_zx[18], mu[1], step_mu[1], cos4[4], sin4[4], hx[3], hy[4], hz[6];
    gfo_problem problem;
} single_contact;

static void single_contact_setup(single_contact *c, gfo_model model)
{
    int32_t i;
    static const gfo_q cos4[4] = {(gfo_q)ONE, 0, (gfo_q)-ONE, 0};
    static const gfo_q sin4[4] = {0, (gfo_q)ONE, 0, (gfo_q)-ONE};
    for (i = 0; i < 18; ++i) {
        c->weight_xz[i] = 0;
        c->weight_zx[i] = 0;
    }
    for (i = 0; i < 3; ++i) {
        c->weight_xx[i] = (gfo_q)(ONE / 2);
        c->q[i] = 0;
        c->weight_xz[i * 6 + i] = (gfo_q)(ONE / 2);   /* hx G': row i, column i */
        c->weight_zx[i * 3 + i] = (gfo_q)(-ONE / 2);  /* -hz G: row i, column i */
        c->hx[i] = (gfo_q)(ONE / 2);
    }
    for (i = 0; i < 4; ++i) {
        c->cos4[i] = cos4[i];
        c->sin4[i] = sin4[i];
        c->hy[i] = (gfo_q)ONE;
    }
    for (i = 0; i < 6; ++i) {
        c->hz[i] = (gfo_q)(ONE / 2);
    }
    c->mu[0] = (gfo_q)(ONE / 2);
    c->step_mu[0] = (gfo_q)(ONE / 4);
    c->problem.model = model;
    c->problem.contacts = 1;
    c->problem.facets = model == GFO_PYRAMID ? 4 : 1;
    c->problem.q_diagonal = 1;
    c->problem.momentum = 0;
    c->problem.weight_xx = c->weight_xx;
    c->problem.q = c->q;
    c->problem.weight_xz = c->weight_xz;
    c->problem.weight_zx = c->weight_zx;
    c->problem.mu = c->mu;
    c->problem.step_mu = c->step_mu;
    c->problem.facet_cos = c->cos4;
    c->problem.facet_sin = c->sin4;
    c->problem.step_x = c->hx;
    c->problem.step_y = c->hy;
    c->problem.step_z = c->hz;
    c->problem.rail_y = NULL; /* the format's range; test_rails and test_envelope set them */
    c->problem.rail_z = NULL;
    c->problem.envelope = NULL;
}

/* With the other coefficients of its accumulation summing to `others`, a weight that brings the
 * magnitude sum to exactly 2^31 passes gfo_init, and one LSB more (of either sign) is refused. */
static void check_range_boundary(single_contact *c, gfo_q *weight, int64_t others)
{
    gfo_solver solver;
    const gfo_q saved = *weight;
    *weight = (gfo_q)(((int64_t)1 << 31) - others);
    CHECK(gfo_init(&solver, &c->problem) == GFO_OK);
    *weight = (gfo_q)-(((int64_t)1 << 31) - others);
    CHECK(gfo_init(&solver, &c->problem) == GFO_OK);
    *weight = (gfo_q)-(((int64_t)1 << 31) - others + 1);
    CHECK(gfo_init(&solver, &c->problem) == GFO_ERR_RANGE);
    *weight = saved;
}

static void test_argument_checks(void)
{
    single_contact c;
    gfo_solver solver = {0};
    gfo_info info;
    gfo_q buffer[GFO_STATE_MAX];
    gfo_q wrench[6] = {0, 0, 0, 0, 0, 0};

    single_contact_setup(&c, GFO_PARABOLOID);
    CHECK(gfo_run(&solver, 1, 0, &info) == GFO_ERR_NOT_READY); /* zeroed, never initialised */
    CHECK(gfo_init(NULL, &c.problem) == GFO_ERR_NULL);
    CHECK(gfo_init(&solver, NULL) == GFO_ERR_NULL);

    c.problem.contacts = 0;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_CONTACTS);
    CHECK(gfo_run(&solver, 1, 0, &info) == GFO_ERR_NOT_READY); /* a failed init leaves it unusable */
    c.problem.contacts = GFO_MAX_CONTACTS + 1;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_CONTACTS);
    c.problem.contacts = 1;

    c.problem.facets = 2;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_FACETS);
    c.problem.facets = 1;
    c.problem.model = (gfo_model)7;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_MODEL);
    c.problem.model = GFO_PYRAMID;
    c.problem.facets = GFO_MAX_FACETS + 1;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_FACETS);
    c.problem.facets = 4;
    c.problem.facet_sin = NULL;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_NULL);
    single_contact_setup(&c, GFO_PARABOLOID);

    c.problem.weight_zx = NULL;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_NULL);
    c.problem.weight_zx = c.weight_zx;
    c.problem.step_mu = NULL;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_NULL);
    c.problem.step_mu = c.step_mu;
    c.hx[1] = 0;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_STEP);
    c.hx[1] = -5;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_STEP);
    c.hx[1] = (gfo_q)(ONE / 2);
    c.hy[0] = (gfo_q)(ONE + 1); /* a y step above 1 could drive y negative */
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_STEP);
    c.hy[0] = (gfo_q)ONE;
    c.hz[5] = 0;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_STEP);
    c.hz[5] = (gfo_q)(ONE / 2);
    c.weight_xz[0] = GFO_Q_MAX; /* the x row's coefficients sum past 2^31 */
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_RANGE);
    c.weight_xz[0] = (gfo_q)(ONE / 2);
    /* each accumulation's sum at exactly 2^31, by a weight that is zero otherwise (a torque
     * column or row): the other terms, hx = hz = 1/2, hx mu = 1/4, |Wxx_ii| = |Wxz_ii| = 1/2 */
    check_range_boundary(&c, &c.weight_xz[0 * 6 + 3], 2 * ONE);     /* t1: hx q, hx 2 t1 y, Wxx, Wxz */
    check_range_boundary(&c, &c.weight_xz[2 * 6 + 3], 7 * ONE / 4); /* n: hx q, hx mu y, Wxx, Wxz */
    check_range_boundary(&c, &c.weight_zx[3 * 3 + 0], 3 * ONE / 2); /* z_4: z itself, hz f_4 */
    single_contact_setup(&c, GFO_PYRAMID);
    check_range_boundary(&c, &c.weight_xz[2 * 6 + 3], 5 * ONE / 2); /* n: hx mu y_j for 4 facets */
    single_contact_setup(&c, GFO_PARABOLOID);
    c.mu[0] = (gfo_q)(((int64_t)1 << 30) + 1);
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_RANGE); /* paraboloid mu above 2^30 (raw) */
    c.mu[0] = (gfo_q)(ONE / 2);

    CHECK(gfo_init(&solver, &c.problem) == GFO_OK);
    CHECK(gfo_run(NULL, 1, 0, &info) == GFO_ERR_NULL);
    CHECK(gfo_run(&solver, 0, 0, &info) == GFO_ERR_MAX_STEPS);
    CHECK(gfo_run(&solver, 1, -1, &info) == GFO_ERR_TOLERANCE);
    CHECK(gfo_run(&solver, 1, 0, NULL) == GFO_OK); /* info is optional */
    CHECK(gfo_set_wrench(&solver, NULL) == GFO_ERR_NULL);
    CHECK(gfo_set_wrench(NULL, wrench) == GFO_ERR_NULL);
    CHECK(gfo_reset(NULL) == GFO_ERR_NULL);
    CHECK(gfo_get_forces(&solver, NULL, 3) == GFO_ERR_NULL);
    CHECK(gfo_get_forces(&solver, buffer, 2) == GFO_ERR_SIZE);
    CHECK(gfo_get_forces(&solver, buffer, 3) == GFO_OK);
    CHECK(gfo_get_state(&solver, buffer, 9) == GFO_ERR_SIZE);
    CHECK(gfo_get_state(&solver, buffer, 10) == GFO_OK); /* 3m + n_g + 6 = 3 + 1 + 6 */
    CHECK(gfo_set_state(&solver, buffer, 11) == GFO_ERR_SIZE);
    CHECK(gfo_set_state(&solver, NULL, 10) == GFO_ERR_NULL);
    buffer[3] = -1; /* y */
    CHECK(gfo_set_state(&solver, buffer, 10) == GFO_ERR_MULTIPLIER);
    buffer[3] = 0;
    buffer[0] = INT32_MIN;
    CHECK(gfo_set_state(&solver, buffer, 10) == GFO_ERR_RANGE);
    buffer[0] = 0;
    CHECK(gfo_set_state(&solver, buffer, 10) == GFO_OK);
}

static void test_messages(void)
{
    const char *unknown = gfo_error_message((gfo_error)-99);
    int code;
    for (code = GFO_ERR_ENVELOPE; code <= GFO_OK; ++code) {
        const char *text = gfo_error_message((gfo_error)code);
        CHECK(text != NULL && text[0] != '\0');
        CHECK(text != unknown); /* every code has its own message */
    }
    CHECK(unknown[0] == 'u');
    CHECK(gfo_status_message(GFO_CONVERGED)[0] == 'c');
    CHECK(gfo_status_message(GFO_MAX_STEPS)[0] == 'n');
    CHECK(gfo_status_message(GFO_SATURATED)[0] == 's');
    CHECK(gfo_status_message(GFO_OUTSIDE_ENVELOPE)[0] == 'o');
    CHECK(gfo_status_message((gfo_status)9)[0] == 'u');
}

/* Rails: refused when <= 0 or given alone; under a load the single contact cannot take at the
 * rails (f_ext pushing it off its surface: the balancing normal force would be negative, so the
 * multiplier and z wind up), y and z stop at their rails, the clamps are counted, and the state
 * comes back to the optimum x = (0, 0, w) once the load is back, without gfo_reset. */
static void test_rails(void)
{
    static single_contact c;
    gfo_solver solver;
    gfo_q rail_y[1] = {(gfo_q)(2 * ONE)}, rail_z[6], state[10], pull[6] = {0, 0, 0, 0, 0, 0};
    gfo_q load[6] = {0, 0, 0, 0, 0, 0};
    gfo_info info;
    int32_t i;
    single_contact_setup(&c, GFO_PARABOLOID);
    for (i = 0; i < 6; ++i) {
        rail_z[i] = (gfo_q)(2 * ONE);
    }
    c.problem.rail_y = rail_y;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_RAIL); /* rail_z missing */
    c.problem.rail_z = rail_z;
    rail_z[3] = 0;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_RAIL);
    rail_z[3] = (gfo_q)(2 * ONE);
    CHECK(gfo_init(&solver, &c.problem) == GFO_OK);
    load[2] = (gfo_q)(-ONE / 2);
    pull[2] = (gfo_q)(4 * ONE); /* pulls the contact off: z integrates it up to its rail */
    CHECK(gfo_set_wrench(&solver, load) == GFO_OK);
    CHECK(gfo_run(&solver, 2000, 1, &info) == GFO_OK && info.status == GFO_CONVERGED);
    CHECK(gfo_set_wrench(&solver, pull) == GFO_OK);
    CHECK(gfo_run(&solver, 500, 1, &info) == GFO_OK && info.status == GFO_SATURATED && info.clamps > 0);
    CHECK(gfo_get_state(&solver, state, 10) == GFO_OK);
    for (i = 4; i < 10; ++i) {
        CHECK(state[i] <= 2 * ONE && state[i] >= -2 * ONE);
    }
    CHECK(state[3] >= 0 && state[3] <= rail_y[0]);
    CHECK(gfo_set_wrench(&solver, load) == GFO_OK);
    CHECK(gfo_run(&solver, 5000, 1, &info) == GFO_OK && info.status == GFO_CONVERGED);
    CHECK(gfo_get_state(&solver, state, 10) == GFO_OK);
    /* within a few LSBs: the run stops in the deadband of tolerance 1 */
    CHECK(state[0] == 0 && state[1] == 0 && state[2] >= ONE / 2 - 4 && state[2] <= ONE / 2 + 4);
    state[3] = rail_y[0] + 1; /* past its rail */
    CHECK(gfo_set_state(&solver, state, 10) == GFO_ERR_RANGE);
}

/* The envelope: exact squared norms, the status while outside, and the flag clearing. */
static void test_envelope(void)
{
    static single_contact c;
    gfo_solver solver;
    gfo_q envelope[2] = {5 * 1024, -1}, wrench[6] = {3 * 1024, 4 * 1024, 0, 0, 0, 0};
    gfo_info info;
    single_contact_setup(&c, GFO_PARABOLOID);
    c.problem.envelope = envelope;
    CHECK(gfo_init(&solver, &c.problem) == GFO_ERR_ENVELOPE);
    envelope[1] = 0;
    CHECK(gfo_init(&solver, &c.problem) == GFO_OK);
    CHECK(gfo_set_wrench(&solver, wrench) == GFO_OK); /* |(3, 4, 0)| = 5: on the bound, inside */
    CHECK(gfo_run(&solver, 1, 0, &info) == GFO_OK && info.status != GFO_OUTSIDE_ENVELOPE);
    wrench[2] = 1;
    CHECK(gfo_set_wrench(&solver, wrench) == GFO_OK);
    CHECK(gfo_run(&solver, 1, 0, &info) == GFO_OK && info.status == GFO_OUTSIDE_ENVELOPE);
    wrench[2] = 0;
    wrench[5] = 1; /* any torque is outside a torque bound of 0 */
    CHECK(gfo_set_wrench(&solver, wrench) == GFO_OK);
    CHECK(gfo_run(&solver, 1, 0, &info) == GFO_OK && info.status == GFO_OUTSIDE_ENVELOPE);
    wrench[5] = 0;
    CHECK(gfo_set_wrench(&solver, wrench) == GFO_OK);
    CHECK(gfo_run(&solver, 1, 0, &info) == GFO_OK && info.status != GFO_OUTSIDE_ENVELOPE);
}

/* The cycle rule (b): x3 <- -x3 + 2 (one unit) cycles with period 2 about 1 (Wxx = -1 on the
 * normal row, hx q = -2: q = -1, hx = 2), y stays 0 (g < 0) and z 0 (G = 0 in this copy). */
static void test_cycle_rule(void)
{
    static single_contact c;
    gfo_solver solver;
    gfo_q state[10] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0}, none[6] = {0, 0, 0, 0, 0, 0};
    gfo_info info;
    int32_t i;
    single_contact_setup(&c, GFO_PARABOLOID);
    for (i = 0; i < 18; ++i) {
        c.weight_xz[i] = 0;
        c.weight_zx[i] = 0;
    }
    c.weight_xx[2] = (gfo_q)-ONE;
    c.hx[2] = (gfo_q)(2 * ONE);
    c.q[2] = (gfo_q)-ONE;
    c.step_mu[0] = (gfo_q)ONE;
    CHECK(gfo_init(&solver, &c.problem) == GFO_OK && gfo_set_wrench(&solver, none) == GFO_OK);
    state[2] = (gfo_q)(ONE + 2); /* changes of 4 LSBs, within 4 x tolerance 1 */
    CHECK(gfo_set_state(&solver, state, 10) == GFO_OK);
    CHECK(gfo_run(&solver, 100, 1, &info) == GFO_OK);
    CHECK(info.status == GFO_CONVERGED && info.steps == 3 && info.last_residual == 4);
    state[2] = (gfo_q)(ONE + 3); /* changes of 6 LSBs: too wide */
    CHECK(gfo_set_state(&solver, state, 10) == GFO_OK);
    CHECK(gfo_run(&solver, 100, 1, &info) == GFO_OK && info.status == GFO_MAX_STEPS);
}

static void test_first_step_by_hand(void)
{
    /* From the cold start x and y do not move (Q 0 + q - G' 0 = 0, g(0) = 0) and z moves by
     * -hz (G 0 + f) = -hz f, so one step gives x = 0, y = 0, z = -hz f: with hz = 1/2 and
     * f = (0, 0, -2, 0, 0, 0), z = (0, 0, 1, 0, 0, 0). */
    single_contact c;
    gfo_solver solver;
    gfo_info info;
    gfo_q state[10];
    const gfo_q wrench[6] = {0, 0, (gfo_q)(-2 * ONE), 0, 0, 0};
    int i;
    single_contact_setup(&c, GFO_PARABOLOID);
    CHECK(gfo_init(&solver, &c.problem) == GFO_OK);
    CHECK(gfo_set_wrench(&solver, wrench) == GFO_OK);
    CHECK(gfo_run(&solver, 1, 0, &info) == GFO_OK);
    CHECK(info.steps == 1 && info.saturations == 0 && info.status == GFO_MAX_STEPS);
    CHECK(info.last_residual == ONE); /* |hz f_3| */
    CHECK(gfo_get_state(&solver, state, 10) == GFO_OK);
    for (i = 0; i < 10; ++i) {
        CHECK(state[i] == (i == 6 ? ONE : 0));
    }
    /* second step: x moves by -hx (Q x - G'z) = (0, 0, 1/2), so x = (0, 0, 1/2) */
    CHECK(gfo_run(&solver, 1, 0, &info) == GFO_OK);
    CHECK(gfo_get_state(&solver, state, 10) == GFO_OK);
    CHECK(state[0] == 0 && state[1] == 0 && state[2] == ONE / 2);
}

static void test_converges_to_hand_optimum(gfo_model model)
{
    single_contact c;
    gfo_solver solver;
    gfo_info info;
    gfo_q forces[3];
    gfo_q state[GFO_STATE_MAX];
    const gfo_q wrench[6] = {0, 0, (gfo_q)(-2 * ONE), 0, 0, 0};
    const gfo_q heavier[6] = {0, 0, (gfo_q)(-3 * ONE), 0, 0, 0};
    const int32_t n_state = model == GFO_PYRAMID ? 3 + 4 + 6 : 3 + 1 + 6;
    int32_t i;
    uint32_t cold_steps;
    single_contact_setup(&c, model);
    CHECK(gfo_init(&solver, &c.problem) == GFO_OK);
    CHECK(gfo_set_wrench(&solver, wrench) == GFO_OK);
    CHECK(gfo_run(&solver, 10000, 1, &info) == GFO_OK);
    CHECK(info.status == GFO_CONVERGED && info.saturations == 0 && info.last_residual <= 1);
    cold_steps = info.steps;
    CHECK(gfo_get_forces(&solver, forces, 3) == GFO_OK);
    CHECK(forces[0] >= -4 && forces[0] <= 4 && forces[1] >= -4 && forces[1] <= 4);
    CHECK(forces[2] >= 2 * ONE - 4 && forces[2] <= 2 * ONE + 4); /* x = (0, 0, 2) within 4 LSBs */
    CHECK(gfo_get_state(&solver, state, (size_t)n_state) == GFO_OK);
    for (i = 3; i < n_state - 6; ++i) {
        CHECK(state[i] >= 0); /* y >= 0 (Theorem 1, exactly) */
    }
    /* warm start: a heavier load, from the previous state */
    CHECK(gfo_set_wrench(&solver, heavier) == GFO_OK);
    CHECK(gfo_run(&solver, 10000, 1, &info) == GFO_OK);
    CHECK(info.status == GFO_CONVERGED);
    CHECK(gfo_get_forces(&solver, forces, 3) == GFO_OK);
    CHECK(forces[2] >= 3 * ONE - 4 && forces[2] <= 3 * ONE + 4);
    /* reset is a cold start again: the same run takes the same steps */
    CHECK(gfo_reset(&solver) == GFO_OK);
    CHECK(gfo_set_wrench(&solver, wrench) == GFO_OK);
    CHECK(gfo_run(&solver, 10000, 1, &info) == GFO_OK);
    CHECK(info.steps == cold_steps);
}

static void test_saturation_is_counted(void)
{
    /* a load near the top of the range: z and x run into the rails */
    single_contact c;
    gfo_solver solver;
    gfo_info info;
    const gfo_q wrench[6] = {0, 0, -GFO_Q_MAX, 0, 0, 0};
    single_contact_setup(&c, GFO_PARABOLOID);
    CHECK(gfo_init(&solver, &c.problem) == GFO_OK);
    CHECK(gfo_set_wrench(&solver, wrench) == GFO_OK);
    CHECK(gfo_run(&solver, 200, 0, &info) == GFO_OK);
    CHECK(info.status == GFO_SATURATED);
    CHECK(info.saturations > 0);
}

/* Momentum at the ends of the range (run under the sanitizers by `make sanitize`: no overflow, no
 * undefined behaviour): states that jump between +-GFO_Q_MAX extrapolate past the range, which is
 * clipped and counted, y^ stays >= 0, and the setters forget the momentum. */
static void test_momentum_at_the_range_ends(gfo_model model)
{
    static single_contact c;
    static gfo_solver solver, plain;
    gfo_info info;
    gfo_q state[GFO_STATE_MAX], other[GFO_STATE_MAX];
    const gfo_q wrench[6] = {GFO_Q_MAX, -GFO_Q_MAX, GFO_Q_MAX, -GFO_Q_MAX, GFO_Q_MAX, -GFO_Q_MAX};
    const int32_t n_g = model == GFO_PYRAMID ? 4 : 1;
    const size_t size = (size_t)(3 + n_g + 6);
    size_t i;
    int round;
    single_contact_setup(&c, model);
    c.problem.momentum = 1;
    CHECK(gfo_init(&solver, &c.problem) == GFO_OK);
    CHECK(gfo_set_wrench(&solver, wrench) == GFO_OK);
    for (round = 0; round < 4; ++round) {
        for (i = 0; i < size; ++i) { /* every signal at an end of the range, the ends swapped each round */
            const int negative = ((int)i + round) % 2 == 1 && (i < 3 || i >= (size_t)(3 + n_g));
            state[i] = negative ? -GFO_Q_MAX : GFO_Q_MAX;
        }
        CHECK(gfo_set_state(&solver, state, size) == GFO_OK);
        CHECK(gfo_run(&solver, 3, 0, &info) == GFO_OK);
        CHECK(info.saturations > 0);
        CHECK(gfo_get_state(&solver, state, size) == GFO_OK);
        for (i = 3; i < (size_t)(3 + n_g); ++i) {
            CHECK(state[i] >= 0);
        }
    }
    /* after gfo_set_state the first step is the plain map's */
    c.problem.momentum = 0;
    CHECK(gfo_init(&plain, &c.problem) == GFO_OK);
    c.problem.momentum = 1;
    CHECK(gfo_set_wrench(&plain, wrench) == GFO_OK);
    CHECK(gfo_set_state(&solver, state, size) == GFO_OK && gfo_set_state(&plain, state, size) == GFO_OK);
    CHECK(gfo_run(&solver, 1, 0, &info) == GFO_OK && gfo_run(&plain, 1, 0, &info) == GFO_OK);
    CHECK(gfo_get_state(&solver, state, size) == GFO_OK && gfo_get_state(&plain, other, size) == GFO_OK);
    for (i = 0; i < size; ++i) {
        CHECK(state[i] == other[i]);
    }
}

/* The dual map (gfo.h, "The dual map") on one contact: K = 4 facets, c = 1/2 (so mu = c / cos(pi/4)
 * = 1/sqrt(2), 1 / (1 + c^2) = 4/5, 1 / (1 + mu^2) = 2/3), G~ = [I3; 0] (v = z1..3), L^-1 = I. */
typedef struct {
    gfo_q weight_xz[18], weight_zx[18], whiten[36], c[1], mu[1], facet_gain[1], edge_gain[1];
    gfo_q cos4[4], sin4[4], edge_cos[4], edge_sin[4];
    gfo_problem problem;
} dual_contact;

/* round(ONE * num / den), den > 0, for the constants below (num * ONE fits 64 bits) */
static gfo_q ratio(int64_t num, int64_t den)
{
    const int64_t scaled = num * ONE;
    return (gfo_q)(scaled >= 0 ? (scaled + den / 2) / den : -((-scaled + den / 2) / den));
}

static void dual_contact_setup(dual_contact *d)
{
    static const int64_t root_half = 7071067812, digits = 10000000000; /* 1/sqrt(2) to 1e-10 */
    int32_t i;
    for (i = 0; i < 36; ++i) {
        d->whiten[i] = i % 7 == 0 ? (gfo_q)ONE : 0;
    }
    for (i = 0; i < 18; ++i) {
        d->weight_xz[i] = i % 7 == 0 ? (gfo_q)ONE : 0; /* row k of G~' (3 x 6) is e_k */
        d->weight_zx[i] = i % 4 == 0 ? (gfo_q)-ONE : 0; /* -G~ (6 x 3): rows 0..2 are -e_k, then 0 */
    }
    for (i = 0; i < 4; ++i) {
        d->cos4[i] = (gfo_q)(i == 0 ? ONE : i == 2 ? -ONE : 0);
        d->sin4[i] = (gfo_q)(i == 1 ? ONE : i == 3 ? -ONE : 0);
        d->edge_cos[i] = ratio(i == 0 || i == 3 ? root_half : -root_half, digits); /* (2i + 1) pi / 4 */
        d->edge_sin[i] = ratio(i < 2 ? root_half : -root_half, digits);
    }
    d->c[0] = (gfo_q)(ONE / 2);
    d->mu[0] = ratio(root_half, digits);
    d->facet_gain[0] = ratio(4, 5);
    d->edge_gain[0] = ratio(2, 3);
    d->problem = (gfo_problem){GFO_PYRAMID_DUAL, 1, 4, 0, NULL, NULL, d->weight_xz, d->weight_zx, d->c, NULL,
                               d->cos4, d->sin4, NULL, NULL, NULL, NULL, NULL, NULL, 0, d->whiten, d->edge_cos,
                               d->edge_sin, d->mu, d->facet_gain, d->edge_gain};
}

/* |a - b| <= 3 LSBs: the hand values are exact, the core rounds each product once */
static int near(gfo_q a, int64_t b)
{
    return a - b <= 3 && b - a <= 3;
}

/* One step from z = (v, 0, 0, 0) under no load; x must be P(v), z+ = z - x exactly. */
static void check_projection(gfo_solver *solver, int64_t v0, int64_t v1, int64_t v2, int64_t x0, int64_t x1,
                             int64_t x2)
{
    gfo_q state[9] = {0, 0, 0, (gfo_q)v0, (gfo_q)v1, (gfo_q)v2, 0, 0, 0};
    gfo_info info;
    CHECK(gfo_set_state(solver, state, 9) == GFO_OK);
    CHECK(gfo_run(solver, 1, 0, &info) == GFO_OK && info.saturations == 0 && info.steps == 1);
    CHECK(gfo_get_state(solver, state, 9) == GFO_OK);
    CHECK(near(state[0], x0) && near(state[1], x1) && near(state[2], x2));
    CHECK(state[3] == v0 - state[0] && state[4] == v1 - state[1] && state[5] == v2 - state[2]);
}

static void test_dual_projection_by_hand(void)
{
    static dual_contact d;
    static gfo_solver solver;
    const gfo_q load[6] = {0, 0, (gfo_q)-ONE, 0, 0, 0};
    gfo_q state[9];
    gfo_info info;
    dual_contact_setup(&d);
    CHECK(gfo_init(&solver, &d.problem) == GFO_OK);
    /* inside (d_0 = 0 <= c): x = v */
    check_projection(&solver, 0, 0, ONE, 0, 0, ONE);
    /* facet 0: excess 2 - 1/2, scaled 6/5: p = (2 - 6/5, 0, 1 + 3/5), and facet 1 holds (-4/5 <= 0) */
    check_projection(&solver, 2 * ONE, 0, ONE, 4 * ONE / 5, 0, 8 * ONE / 5);
    /* facets 0 and 1 tie (facet 0 taken), p = (4/5, 2, 8/5) breaks facet 1: the edge at pi/4,
     * r = (1/2, 1/2, 1), r.v = 3, x = 3 / (3/2) r = (1, 1, 2) */
    check_projection(&solver, 2 * ONE, 2 * ONE, ONE, ONE, ONE, 2 * ONE);
    /* the polar cone: r.v = -1 < 0 on the edge, x = 0 */
    check_projection(&solver, 0, 0, -ONE, 0, 0, 0);
    /* under f_ext = (0, 0, -1): z = (0, 0, 1) after one step (x = 0), then x = (0, 0, 1) and the
     * gradient is 0 exactly */
    CHECK(gfo_reset(&solver) == GFO_OK && gfo_set_wrench(&solver, load) == GFO_OK);
    CHECK(gfo_run(&solver, 10, 0, &info) == GFO_OK && info.status == GFO_CONVERGED && info.steps == 2);
    CHECK(info.last_residual == 0 && gfo_get_state(&solver, state, 9) == GFO_OK);
    CHECK(state[0] == 0 && state[1] == 0 && state[2] == ONE && state[5] == ONE && state[3] == 0);
}

static void test_dual_argument_checks(void)
{
    static dual_contact d;
    static gfo_solver solver;
    gfo_q rail[6] = {1, 1, 1, 1, 1, 1}, buffer[GFO_STATE_MAX];
    dual_contact_setup(&d);
    d.facet_gain[0] = 0;
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_FRICTION);
    d.facet_gain[0] = (gfo_q)(ONE + 1);
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_FRICTION);
    dual_contact_setup(&d);
    d.c[0] = -1;
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_FRICTION);
    dual_contact_setup(&d);
    d.mu[0] = -1;
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_FRICTION);
    dual_contact_setup(&d);
    d.problem.rail_y = rail; /* no multipliers: no rail_y */
    d.problem.rail_z = rail;
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_RAIL);
    d.problem.rail_y = NULL; /* rail_z alone is the dual map's */
    CHECK(gfo_init(&solver, &d.problem) == GFO_OK);
    rail[2] = 0;
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_RAIL);
    dual_contact_setup(&d);
    d.problem.whiten = NULL;
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_NULL);
    dual_contact_setup(&d);
    d.problem.facets = 2;
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_FACETS);
    dual_contact_setup(&d);
    d.weight_xz[0] = GFO_Q_MAX; /* a v row sums to 2^31 - 1 + 2 */
    d.weight_xz[1] = 2;
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_RANGE);
    dual_contact_setup(&d);
    d.whiten[5] = (gfo_q)(GFO_ACC_LIMIT - 2 * ONE + 1); /* z row 0: ONE + ONE (its -G~) + ONE + this */
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_RANGE);
    d.whiten[5] = (gfo_q)(GFO_ACC_LIMIT - 3 * ONE); /* exactly the limit */
    CHECK(gfo_init(&solver, &d.problem) == GFO_OK);
    dual_contact_setup(&d);
    d.c[0] = (gfo_q)(GFO_ACC_LIMIT - ONE); /* facet 0: ONE + 0 + c, at the limit */
    CHECK(gfo_init(&solver, &d.problem) == GFO_OK);
    d.edge_cos[0] = GFO_Q_MAX; /* an edge: 2^31 - 1 + sin */
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_RANGE);
    dual_contact_setup(&d);
    CHECK(gfo_init(&solver, &d.problem) == GFO_OK);
    CHECK(gfo_get_state(&solver, buffer, 9) == GFO_OK && gfo_get_state(&solver, buffer, 13) == GFO_ERR_SIZE);
    CHECK(gfo_error_message(GFO_ERR_FRICTION)[0] == 'd');
}

/* Every constant at the end gfo_check_dual allows and every signal at an end of the range, with and
 * without momentum: no overflow (the sanitizers' build checks it), clips counted, the state in range. */
static void test_dual_at_the_range_ends(int32_t momentum)
{
    static dual_contact d;
    static gfo_solver solver;
    const gfo_q wrench[6] = {GFO_Q_MAX, -GFO_Q_MAX, GFO_Q_MAX, -GFO_Q_MAX, GFO_Q_MAX, -GFO_Q_MAX};
    gfo_q state[9];
    gfo_info info;
    int32_t i, round;
    dual_contact_setup(&d);
    for (i = 0; i < 18; ++i) {
        d.weight_xz[i] = (gfo_q)(GFO_ACC_LIMIT / 6 * (i % 2 ? -1 : 1));
        d.weight_zx[i] = (gfo_q)((GFO_ACC_LIMIT - ONE) / 6 * (i % 3 ? 1 : -1));
    }
    for (i = 0; i < 36; ++i) {
        d.whiten[i] = (gfo_q)((GFO_ACC_LIMIT - ONE) / 12 * (i % 5 ? 1 : -1));
    }
    d.c[0] = (gfo_q)(GFO_ACC_LIMIT - 2 * ONE); /* facets: |cos| + |sin| + c <= 2^31 */
    d.mu[0] = GFO_Q_MAX;
    d.facet_gain[0] = d.edge_gain[0] = (gfo_q)ONE;
    d.problem.momentum = momentum;
    CHECK(gfo_init(&solver, &d.problem) == GFO_OK);
    CHECK(gfo_set_wrench(&solver, wrench) == GFO_OK);
    for (round = 0; round < 6; ++round) {
        for (i = 0; i < 9; ++i) {
            state[i] = (i + round) % 3 == 0 ? -GFO_Q_MAX : (i + round) % 3 == 1 ? GFO_Q_MAX : (gfo_q)(round - 3);
        }
        CHECK(gfo_set_state(&solver, state, 9) == GFO_OK);
        CHECK(gfo_run(&solver, 4, 0, &info) == GFO_OK && info.saturations > 0 && info.status == GFO_SATURATED);
        CHECK(gfo_get_state(&solver, state, 9) == GFO_OK);
        for (i = 0; i < 9; ++i) {
            CHECK(state[i] >= -GFO_Q_MAX);
        }
    }
}

/* The paraboloid's projection (gfo.h, "The paraboloid's dual map") against points derived by hand:
 * for v = (w, s) outside |t|^2 <= mu n, x = (w / (1 + 2 l), s + mu l) with l > 0 the root of
 * |w|^2 / (1 + 2 l)^2 = mu (s + mu l); each case picks x on the paraboloid and l, then
 * w = (1 + 2 l) t and s = n - mu l. Every value is given in units of 1/160 (all formats hold |v| < 8;
 * in Q.8 some are rounded, within the 3 LSBs of `near`). */
static void check_paraboloid(int64_t mu, int64_t a, int64_t b, int64_t c, int64_t t0, int64_t t1, int64_t n)
{
    const gfo_q v[3] = {(gfo_q)(a * ONE / 160), (gfo_q)(b * ONE / 160), (gfo_q)(c * ONE / 160)};
    gfo_q x[3];
    uint32_t clips = 0;
    gfo_project_paraboloid((gfo_q)(mu * ONE / 160), v, x, &clips);
    CHECK(clips == 0);
    CHECK(near(x[0], t0 * ONE / 160) && near(x[1], t1 * ONE / 160) && near(x[2], n * ONE / 160));
}

static void test_paraboloid_projection_by_hand(void)
{
    const gfo_q big[3] = {GFO_Q_MAX, GFO_Q_MAX, GFO_Q_MAX}, far[3] = {GFO_Q_MAX, 0, 0};
    gfo_q x[3];
    uint32_t clips = 0;
    check_paraboloid(160, 160, 0, 320, 160, 0, 320);     /* inside, mu = 1: |w|^2 = 1 <= 2 */
    check_paraboloid(160, 160, 0, 160, 160, 0, 160);     /* on the boundary: kept (the test is exact) */
    check_paraboloid(160, 320, 0, 80, 160, 0, 160);      /* l = 1/2, g = 1/2: (2, 0, 1/2) -> (1, 0, 1) */
    check_paraboloid(160, 480, 0, 0, 160, 0, 160);       /* l = 1, g = 1/3 (scale e = 1): (3, 0, 0) -> (1, 0, 1) */
    check_paraboloid(160, 640, 0, -80, 160, 0, 160);     /* l = 3/2, g = 1/4 exactly 2^-2 (e = 2) */
    check_paraboloid(320, 480, 640, -560, 96, 128, 80);  /* mu = 2, l = 2, g = 1/5: (3, 4, -7/2) */
    check_paraboloid(10, 640, 0, 85, 40, 0, 160);        /* mu = 1/16, l = 15/2, g = 1/16 (e = 4) */
    check_paraboloid(160, 0, 0, -160, 0, 0, 0);          /* w = 0, s < 0: the origin */
    check_paraboloid(160, 0, -320, 80, 0, -160, 160);    /* the sign of w kept: (0, -2, 1/2) -> (0, -1, 1) */
    /* mu = 1 LSB and v = (W, 0, 0), W = 2^31 - 1 LSBs: t (1 + 2 n / mu) = W and n = t^2 / mu give,
     * in LSBs, t^3 = (W - t) / 2, t = 1023.99983 and n = t^2 = 1048575.65 in every format */
    gfo_project_paraboloid(1, far, x, &clips);
    CHECK(clips == 0 && near(x[0], 1024) && x[1] == 0 && near(x[2], 1048576));
    /* v = (M, M, M), mu = M = 2^31 - 1 LSBs: n > s = M, beyond the range: clipped once; t = g w keeps
     * t1 = t2 > 0 */
    gfo_project_paraboloid(GFO_Q_MAX, big, x, &clips);
    CHECK(clips == 1 && x[2] == GFO_Q_MAX && x[0] == x[1] && x[0] > 0);
}

/* The paraboloid's dual map in the solver: the dual map's one contact (G~ = [I3; 0], L^-1 = I) with
 * mu = 1; its argument checks, and one step from z = v that gives x = P(v) and z+ = z - x. */
static void test_paraboloid_dual(void)
{
    static dual_contact d;
    static gfo_solver solver;
    gfo_q state[9] = {0, 0, 0, (gfo_q)(2 * ONE), 0, (gfo_q)(ONE / 2), 0, 0, 0};
    gfo_info info;
    dual_contact_setup(&d);
    d.problem.model = GFO_PARABOLOID_DUAL;
    d.problem.facets = 0;
    d.c[0] = (gfo_q)ONE;
    d.problem.facet_cos = d.problem.facet_sin = d.problem.edge_cos = d.problem.edge_sin = NULL;
    d.problem.edge_mu = d.problem.facet_gain = d.problem.edge_gain = NULL; /* not read */
    CHECK(gfo_init(&solver, &d.problem) == GFO_OK);
    CHECK(gfo_set_state(&solver, state, 9) == GFO_OK && gfo_run(&solver, 1, 0, &info) == GFO_OK);
    CHECK(gfo_get_state(&solver, state, 9) == GFO_OK && info.saturations == 0);
    CHECK(near(state[0], ONE) && near(state[1], 0) && near(state[2], ONE)); /* (2, 0, 1/2) -> (1, 0, 1) */
    CHECK(state[3] == 2 * ONE - state[0] && state[5] == ONE / 2 - state[2]);
    CHECK(gfo_get_state(&solver, state, 9) == GFO_OK && gfo_get_state(&solver, state, 10) == GFO_ERR_SIZE);
    d.c[0] = 0; /* gfo_project_paraboloid divides by mu */
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_FRICTION);
    d.c[0] = (gfo_q)ONE;
    d.problem.facets = 1;
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_FACETS);
    d.problem.facets = 0;
    d.problem.whiten = NULL;
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_NULL);
    d.problem.whiten = d.whiten;
    d.weight_xz[0] = GFO_Q_MAX; /* a v row sums to 2^31 - 1 + 2 */
    d.weight_xz[1] = 2;
    CHECK(gfo_init(&solver, &d.problem) == GFO_ERR_RANGE);
}

/* Every constant at the end the paraboloid's dual map allows (mu from 1 LSB to the range) and every
 * signal at an end of the range, with and without momentum: no overflow, the state in range. */
static void test_paraboloid_dual_at_the_range_ends(int32_t momentum)
{
    static dual_contact d;
    static gfo_solver solver;
    const gfo_q wrench[6] = {GFO_Q_MAX, -GFO_Q_MAX, GFO_Q_MAX, -GFO_Q_MAX, GFO_Q_MAX, -GFO_Q_MAX};
    const gfo_q mus[3] = {1, (gfo_q)ONE, GFO_Q_MAX};
    gfo_q state[9];
    gfo_info info;
    int32_t i, round;
    dual_contact_setup(&d);
    for (i = 0; i < 18; ++i) {
        d.weight_xz[i] = (gfo_q)(GFO_ACC_LIMIT / 6 * (i % 2 ? -1 : 1));
        d.weight_zx[i] = (gfo_q)((GFO_ACC_LIMIT - ONE) / 6 * (i % 3 ? 1 : -1));
    }
    for (i = 0; i < 36; ++i) {
        d.whiten[i] = (gfo_q)((GFO_ACC_LIMIT - ONE) / 12 * (i % 5 ? 1 : -1));
    }
    d.problem.model = GFO_PARABOLOID_DUAL;
    d.problem.facets = 0;
    d.problem.momentum = momentum;
    for (round = 0; round < 9; ++round) {
        d.c[0] = mus[round % 3];
        CHECK(gfo_init(&solver, &d.problem) == GFO_OK && gfo_set_wrench(&solver, wrench) == GFO_OK);
        for (i = 0; i < 9; ++i) {
            state[i] = (i + round) % 3 == 0 ? -GFO_Q_MAX : (i + round) % 3 == 1 ? GFO_Q_MAX : (gfo_q)(round - 3);
        }
        CHECK(gfo_set_state(&solver, state, 9) == GFO_OK);
        CHECK(gfo_run(&solver, 4, 0, &info) == GFO_OK && info.saturations > 0 && info.status == GFO_SATURATED);
        CHECK(gfo_get_state(&solver, state, 9) == GFO_OK);
        for (i = 0; i < 9; ++i) {
            CHECK(state[i] >= -GFO_Q_MAX);
        }
    }
}

int main(void)
{
    test_round_narrow();
    test_change_and_mul();
    test_argument_checks();
    test_messages();
    test_first_step_by_hand();
    test_converges_to_hand_optimum(GFO_PARABOLOID);
    test_converges_to_hand_optimum(GFO_PYRAMID);
    test_saturation_is_counted();
    test_rails();
    test_envelope();
    test_cycle_rule();
    test_momentum_at_the_range_ends(GFO_PARABOLOID);
    test_momentum_at_the_range_ends(GFO_PYRAMID);
    test_dual_projection_by_hand();
    test_dual_argument_checks();
    test_dual_at_the_range_ends(0);
    test_dual_at_the_range_ends(1);
    test_paraboloid_projection_by_hand();
    test_paraboloid_dual();
    test_paraboloid_dual_at_the_range_ends(0);
    test_paraboloid_dual_at_the_range_ends(1);
    printf("gfo unit tests (GFO_FRAC_BITS=%d): %d checks, %d failures\n", GFO_FRAC_BITS, checks, failures);
    return failures == 0 ? 0 : 1;
}
