/*
 * bench.c - executed-instruction counts of the core on the built-in test problems (vectors.h),
 * for scripts/footprint.py. Run under QEMU with -icount shift=0 (see fw_platform.h).
 *
 * Prints "calibrate <iterations> <count>": fw_calibrate's 2 instructions per iteration against
 * the counter (on RV32 the count is instructions; on Arm, SysTick ticks); then per case
 * "bench <name> <m> <facets> <steps> <count>": one gfo_run of FW_BENCH_STEPS steps (tolerance 0,
 * so it runs them all unless the state stops changing) from the cold start with the case's
 * first wrench, call overhead included.
 */
#include "fw_platform.h"
#include "fw_text.h"
#include "gfo.h"
#include "vectors.h"

#ifndef FW_BENCH_STEPS
#error "FW_BENCH_STEPS: the Makefile sets it (BENCH_STEPS)"
#endif
#define FW_CALIBRATION_ITERATIONS 100000u

static gfo_solver fw_solver;

static void fw_line_end(uint32_t count)
{
    fw_write(" ");
    fw_put_unsigned(count);
    fw_write("\n");
}

int main(void)
{
    uint32_t start, count;
    int32_t i;
    gfo_info info;
    int failures = 0;

    fw_write("gfo-bench\n");
    fw_counter_start();
    start = fw_counter();
    fw_calibrate(FW_CALIBRATION_ITERATIONS);
    count = fw_counter() - start;
    fw_write("calibrate ");
    fw_put_unsigned(FW_CALIBRATION_ITERATIONS);
    fw_line_end(count);

    for (i = 0; i < FW_CASE_COUNT; ++i) {
        const fw_case *c = &fw_cases[i];
        if (gfo_init(&fw_solver, c->problem) != GFO_OK || gfo_set_wrench(&fw_solver, c->rows) != GFO_OK) {
            ++failures;
            continue;
        }
        start = fw_counter();
        if (gfo_run(&fw_solver, FW_BENCH_STEPS, 0, &info) != GFO_OK) {
            ++failures;
            continue;
        }
        count = fw_counter() - start;
        fw_write("bench ");
        fw_write(c->name);
        fw_write(" ");
        fw_put_signed(c->problem->contacts);
        fw_write(" ");
        fw_put_signed(c->problem->facets);
        fw_write(" ");
        fw_put_unsigned(info.steps);
        fw_line_end(count);
    }
    fw_write(failures == 0 ? "end 0\n" : "end 1\n");
    return failures;
}
