/*
 * firmware.c - the test firmware: runs the core on the built-in test problems (vectors.h) and
 * prints, per case, a digest of the state after every step, the outcome of a final run and the
 * final state (the format and the schedule are described in fixedpoint/firmware_vectors.py). The same source
 * is built for the host and for every cross target; the outputs must be identical.
 *
 * Output: a first line "gfo-firmware <target>", the cases, and a last line "end <failures>".
 * The exit status is the number of failed checks (calls that returned an error), 0 when all
 * went well.
 */
#include "fw_platform.h"
#include "fw_text.h"
#include "gfo.h"
#include "vectors.h"

#ifndef FW_TARGET
#define FW_TARGET "unknown"
#endif

#define FW_FNV_OFFSET 2166136261u
#define FW_FNV_PRIME 16777619u

static gfo_solver fw_solver;
static gfo_q fw_state[GFO_STATE_MAX];
static uint32_t fw_failures;

static void fw_check(gfo_error error, const char *call)
{
    if (error != GFO_OK) {
        ++fw_failures;
        fw_write("error ");
        fw_write(call);
        fw_write(": ");
        fw_write(gfo_error_message(error));
        fw_write("\n");
    }
}

static uint32_t fw_fold(uint32_t digest, uint32_t word)
{
    return (digest ^ word) * FW_FNV_PRIME;
}

static size_t fw_state_size(const gfo_problem *p)
{
    return (size_t)(3 * p->contacts + (p->model == GFO_PYRAMID_DUAL ? 0 : p->contacts * p->facets) + 6);
}

/* The digest of the state and of the outcome after one step. */
static uint32_t fw_fold_step(uint32_t digest, size_t size, const gfo_info *info)
{
    size_t i;
    fw_check(gfo_get_state(&fw_solver, fw_state, size), "gfo_get_state");
    for (i = 0; i < size; ++i) {
        digest = fw_fold(digest, (uint32_t)fw_state[i]);
    }
    digest = fw_fold(digest, (uint32_t)info->status);
    digest = fw_fold(digest, info->steps);
    digest = fw_fold(digest, info->saturations);
    digest = fw_fold(digest, info->last_residual);
    return fw_fold(digest, info->clamps);
}

static void fw_run_case(const fw_case *c)
{
    const size_t size = fw_state_size(c->problem);
    uint32_t digest = FW_FNV_OFFSET, hashed = 0;
    gfo_info info = {GFO_MAX_STEPS, 0, 0, 0, 0};
    int32_t row, step;
    size_t i;

    fw_check(gfo_init(&fw_solver, c->problem), "gfo_init");
    for (row = 0; row < c->row_count; ++row) {
        const int32_t steps = row == 0 ? c->first_steps : c->steps_per_row;
        fw_check(gfo_set_wrench(&fw_solver, &c->rows[6 * row]), "gfo_set_wrench");
        for (step = 0; step < steps; ++step) {
            fw_check(gfo_run(&fw_solver, 1, 0, &info), "gfo_run");
            digest = fw_fold_step(digest, size, &info);
            ++hashed;
        }
    }
    fw_check(gfo_run(&fw_solver, (uint32_t)c->final_steps, c->final_tolerance, &info), "gfo_run");
    fw_check(gfo_get_state(&fw_solver, fw_state, size), "gfo_get_state");

    fw_write("case ");
    fw_write(c->name);
    fw_write(" m ");
    fw_put_signed(c->problem->contacts);
    fw_write(" facets ");
    fw_put_signed(c->problem->facets);
    fw_write("\ndigest ");
    fw_put_unsigned(hashed);
    fw_write(" ");
    fw_put_hex(digest);
    fw_write("\nfinal ");
    fw_put_signed((int32_t)info.status);
    fw_write(" ");
    fw_put_unsigned(info.steps);
    fw_write(" ");
    fw_put_unsigned(info.saturations);
    fw_write(" ");
    fw_put_unsigned(info.last_residual);
    fw_write(" ");
    fw_put_unsigned(info.clamps);
    fw_write("\nstate");
    for (i = 0; i < size; ++i) {
        fw_write(" ");
        fw_put_hex((uint32_t)fw_state[i]);
    }
    fw_write("\n");
}

int main(void)
{
    int32_t i;
    fw_write("gfo-firmware " FW_TARGET "\n");
    if (gfo_frac_bits() != GFO_FRAC_BITS) {
        ++fw_failures;
        fw_write("error: the core was built with another GFO_FRAC_BITS\n");
    }
    for (i = 0; i < FW_CASE_COUNT; ++i) {
        fw_run_case(&fw_cases[i]);
    }
    fw_write("end ");
    fw_put_unsigned(fw_failures);
    fw_write("\n");
    return fw_failures < 100u ? (int)fw_failures : 100;
}
