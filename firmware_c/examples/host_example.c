/*
 * A host example of the gfo core: the paper's example (three fingers on a box, mu = 0.6, the
 * paraboloid model, a 0.1 kg load plus the centripetal term, f_ext = (0, 0, 0.988, 0, 0, 0) N)
 * in its own units (reference force 1 N, reference length 1 m), so that every constant below can
 * be read against docs/mathematics.md section 4. The constants would normally come from the Python package
 * (fixedpoint), which also chooses the scaling and the per-integrator steps; here the steps are a
 * plain choice that settles this problem (hx = 1/4, hy = 1, hz = 1), folded into the weights as
 * the core takes them: Wxx = I - hx Q = 3I/4, Wxz = hx G' (below), Wzx = -hz G = -G (below),
 * hx mu = 0.15.
 *
 * Prints the contact forces [t1, t2, n] per finger; the optimum is
 * (0, -0.494, 0.406727), (0, 0, 0), (0, 0.494, 0.406727) N. Exit status 0 when the core
 * converged without saturation.
 */
#include <stdio.h>

#include "gfo.h"

/* num / den in Q.F, rounded half up, for num >= 0 and den > 0 */
#define Q_RATIO(num, den) ((gfo_q)(((int64_t)(num) * GFO_Q_ONE + (den) / 2) / (den)))
#define Q_INT(v) ((gfo_q)((v) * GFO_Q_ONE))

/* -G, G = [R_i ; skew(p_i) R_i], p = (0,1,0), (1,0.5,0), (0,-1,0), inward normals (0,-1,0),
 * (-1,0,0), (0,1,0), default tangents (gfonet's convention, circuit/problem.py) */
static const gfo_q minus_grasp[6 * 9] = {
    Q_INT(-1), 0, 0, 0, 0, Q_INT(1), Q_INT(-1), 0, 0,
    0, 0, Q_INT(1), Q_INT(-1), 0, 0, 0, 0, Q_INT(-1),
    0, Q_INT(-1), 0, 0, Q_INT(1), 0, 0, Q_INT(1), 0,
    0, Q_INT(-1), 0, 0, Q_RATIO(1, 2), 0, 0, Q_INT(-1), 0,
    0, 0, 0, 0, Q_INT(-1), 0, 0, 0, 0,
    Q_INT(1), 0, 0, Q_INT(-1), 0, -Q_RATIO(1, 2), Q_INT(-1), 0, 0,
};
/* hx G' with hx = 1/4: row i is column i of G, divided by 4 */
static const gfo_q step_grasp_t[9 * 6] = {
    Q_RATIO(1, 4), 0, 0, 0, 0, -Q_RATIO(1, 4),
    0, 0, Q_RATIO(1, 4), Q_RATIO(1, 4), 0, 0,
    0, -Q_RATIO(1, 4), 0, 0, 0, 0,
    0, Q_RATIO(1, 4), 0, 0, 0, Q_RATIO(1, 4),
    0, 0, -Q_RATIO(1, 4), -Q_RATIO(1, 8), Q_RATIO(1, 4), 0,
    -Q_RATIO(1, 4), 0, 0, 0, 0, Q_RATIO(1, 8),
    Q_RATIO(1, 4), 0, 0, 0, 0, Q_RATIO(1, 4),
    0, 0, -Q_RATIO(1, 4), Q_RATIO(1, 4), 0, 0,
    0, Q_RATIO(1, 4), 0, 0, 0, 0,
};
static const gfo_q x_self[9] = {Q_RATIO(3, 4), Q_RATIO(3, 4), Q_RATIO(3, 4), Q_RATIO(3, 4), Q_RATIO(3, 4),
                                Q_RATIO(3, 4), Q_RATIO(3, 4), Q_RATIO(3, 4), Q_RATIO(3, 4)}; /* 1 - hx Q_ii */
static const gfo_q zeros[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
static const gfo_q mu[3] = {Q_RATIO(6, 10), Q_RATIO(6, 10), Q_RATIO(6, 10)};
static const gfo_q step_mu[3] = {Q_RATIO(15, 100), Q_RATIO(15, 100), Q_RATIO(15, 100)};
static const gfo_q step_x[9] = {Q_RATIO(1, 4), Q_RATIO(1, 4), Q_RATIO(1, 4), Q_RATIO(1, 4), Q_RATIO(1, 4),
                                Q_RATIO(1, 4), Q_RATIO(1, 4), Q_RATIO(1, 4), Q_RATIO(1, 4)};
static const gfo_q step_y[3] = {Q_INT(1), Q_INT(1), Q_INT(1)};
static const gfo_q step_z[6] = {Q_INT(1), Q_INT(1), Q_INT(1), Q_INT(1), Q_INT(1), Q_INT(1)};

int main(void)
{
    const gfo_problem problem = {GFO_PARABOLOID, 3, 1, 1, x_self, zeros, step_grasp_t, minus_grasp, mu,
                                 step_mu, NULL, NULL, step_x, step_y, step_z, NULL, NULL, NULL, 0,
                                 NULL, NULL, NULL, NULL, NULL, NULL};
    const gfo_q wrench[6] = {0, 0, Q_RATIO(988, 1000), 0, 0, 0};
    static gfo_solver solver; /* static: large, keep it off the stack */
    gfo_info info;
    gfo_q forces[9];
    gfo_error error;
    int i;

    error = gfo_init(&solver, &problem);
    if (error == GFO_OK) {
        error = gfo_set_wrench(&solver, wrench);
    }
    if (error == GFO_OK) {
        error = gfo_run(&solver, 20000, 1, &info);
    }
    if (error == GFO_OK) {
        error = gfo_get_forces(&solver, forces, 9);
    }
    if (error != GFO_OK) {
        printf("error %d: %s\n", (int)error, gfo_error_message(error));
        return 2;
    }
    printf("%s after %u steps, %u saturations (Q%d.%d)\n", gfo_status_message(info.status),
           (unsigned)info.steps, (unsigned)info.saturations, 31 - GFO_FRAC_BITS, GFO_FRAC_BITS);
    for (i = 0; i < 3; ++i) { /* printing in floating point is the host's business, not the core's */
        printf("finger %d: t1 %+.6f  t2 %+.6f  n %+.6f N\n", i + 1, forces[3 * i] / (double)GFO_Q_ONE,
               forces[3 * i + 1] / (double)GFO_Q_ONE, forces[3 * i + 2] / (double)GFO_Q_ONE);
    }
    return info.status == GFO_CONVERGED ? 0 : 1;
}
