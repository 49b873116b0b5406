"""Integer-only unit conversions (fixedpoint.units): the exact integer rule against the float
conversion it stands for, the generated C against the Python twin, and the refusals."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from support import ROOT

from fixedpoint.qformat import Q_MAX, FormatError
from fixedpoint.units import INT32_MAX, IntegerUnits, Multiplier

F = 24
# a 5 cm grasp's scaling: forces in units of 2 N, lengths of 5 cm
UNITS = IntegerUnits.for_scaling(force_unit=2.0, length_unit=0.05, frac_bits=F)
# a whitened design: the core's wrench = L^-1 f_ext (lower triangular, mixed signs), per-contact units
WHITENING_INVERSE = np.tril(np.random.default_rng(5).normal(size=(6, 6))) * [1, 1, 1, 20, 20, 20]
CONTACT_UNITS = [0.5, 2.0, 3.0, 0.25]
WHITENED = IntegerUnits.for_matrix(WHITENING_INVERSE, CONTACT_UNITS, frac_bits=F)
EDGES = np.array([0, 1, -1, 2, -2, 3, 1000, -1000, 2**31 - 1, -(2**31), 2**30, -(2**30) - 1])


def inputs(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    magnitudes = 2.0 ** rng.uniform(0, 31, size=count)
    values = np.sign(rng.normal(size=count)) * np.floor(magnitudes)
    return np.clip(np.concatenate([EDGES, values]), -(2**31), 2**31 - 1).astype(np.int64)


def test_the_integer_rule_is_within_an_lsb_of_the_float_conversion():
    v = inputs(5000, 1)
    wrench = np.stack([v] * 6, axis=-1)
    exact = [F_ * v.astype(float) for F_ in (2.0**F * 1e-6 / 2.0,) * 3 + (2.0**F * 1e-6 / (2.0 * 0.05),) * 3]
    got = UNITS.wrench_to_core(wrench)
    for r in range(6):
        want = np.clip(exact[r], -Q_MAX, Q_MAX)
        assert np.all(np.abs(got[:, r] - want) <= 0.5 + np.abs(want) * 2.0**-30)
    raw = np.clip(v, -Q_MAX, Q_MAX)
    micro = raw * 2.0 * 2.0**-F / 1e-6
    forces = UNITS.forces_from_core(raw)
    want = np.clip(micro, -INT32_MAX, INT32_MAX)
    assert np.all(np.abs(forces - want) <= 0.5 + np.abs(want) * 2.0**-30)


def test_a_whitened_row_is_within_an_lsb_per_term_of_the_float_product():
    rng = np.random.default_rng(3)
    wrench = rng.integers(-(2**24), 2**24, size=(4000, 6))  # up to 16 N, 16 N m in micro-units
    exact = wrench * 1e-6 @ WHITENING_INVERSE.T * 2.0**F
    got = WHITENED.wrench_to_core(wrench)
    terms = np.count_nonzero(WHITENING_INVERSE, axis=1)
    inside = np.all(np.abs(exact) < Q_MAX, axis=1)
    assert np.all(np.abs(got - exact)[inside] <= terms * (0.5 + np.abs(exact[inside]).max() * 2.0**-30))
    assert np.all(np.abs(got) <= Q_MAX)  # and saturated where the product is beyond the range
    raw = rng.integers(-(2**30), 2**30, size=(100, 12))
    want = raw * np.repeat(CONTACT_UNITS, 3) * 2.0**-F / 1e-6
    assert np.all(
        np.abs(WHITENED.forces_from_core(raw) - np.clip(want, -INT32_MAX, INT32_MAX)) <= 0.5 + 1e-6 * np.abs(want)
    )


def test_halves_round_away_from_zero_and_results_saturate():
    half = Multiplier(2**30, 31)  # exactly 1/2
    assert list(half.apply([1, -1, 3, -3, 4], Q_MAX)) == [1, -1, 2, -2, 2]
    double = Multiplier(2**30, 29)  # exactly 2
    assert list(double.apply([2**31 - 1, -(2**31)], Q_MAX)) == [Q_MAX, -Q_MAX]


def test_units_no_integer_rule_can_hold_are_refused():
    with pytest.raises(FormatError, match="finer input unit"):
        IntegerUnits.for_scaling(force_unit=1e-12, length_unit=1.0, frac_bits=F, force_lsb=1.0)
    with pytest.raises(FormatError, match="force"):
        Multiplier.of(float("nan"), "force")


@pytest.mark.parametrize("units", [UNITS, WHITENED], ids=["uniform", "whitened"])
def test_the_generated_c_does_what_the_python_twin_does(tmp_path, units):
    compiler = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    assert compiler, "a C compiler is needed (scripts/test.sh installs gcc)"
    (tmp_path / "units.h").write_text(units.c_source("grasp"))
    (tmp_path / "main.c").write_text(
        """#include <stdio.h>
#include "gfo.h"
#include "units.h"
int main(void)
{
    long long v;
    while (scanf("%lld", &v) == 1) {
        int32_t in[6], forces_out[12];
        gfo_q out[6], raw[12];
        int r;
        for (r = 0; r < 6; ++r) {
            in[r] = (int32_t)(r % 2 ? -v / (r + 1) : v); /* mixed signs and sizes in one wrench */
        }
        grasp_wrench_to_core(in, out);
        for (r = 0; r < 12; ++r) {
            raw[r] = v < -GFO_Q_MAX ? -GFO_Q_MAX : (gfo_q)v;
        }
        grasp_forces_from_core(raw, forces_out, 12);
        for (r = 0; r < 6; ++r) {
            printf("%ld ", (long)out[r]);
        }
        for (r = 0; r < 12; ++r) {
            printf("%ld ", (long)forces_out[r]);
        }
        printf("\\n");
    }
    return 0;
}
"""
    )
    binary = tmp_path / "units"
    subprocess.run(
        [
            compiler,
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            f"-I{ROOT / 'firmware_c' / 'include'}",
            str(tmp_path / "main.c"),
            "-o",
            str(binary),
        ],
        check=True,
    )
    v = inputs(3000, 2)
    done = subprocess.run([str(binary)], input="\n".join(map(str, v)), capture_output=True, text=True, check=True)
    got = np.array([line.split() for line in done.stdout.splitlines()], dtype=np.int64)
    truncated = [np.sign(v) * (np.abs(v) // (r + 1)) for r in range(6)]  # C division truncates
    wrench = np.stack([v if r % 2 == 0 else -truncated[r] for r in range(6)], axis=-1)
    assert np.array_equal(got[:, :6], units.wrench_to_core(wrench))
    assert np.array_equal(got[:, 6:], units.forces_from_core(np.stack([np.clip(v, -Q_MAX, Q_MAX)] * 12, axis=-1)))
