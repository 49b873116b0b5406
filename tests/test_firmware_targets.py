"""The fixed-point core on real targets: the test firmware (firmware_c/targets/) built for the host
and cross-compiled for Cortex-M0+, M3, M4, M7 and RV32, run under QEMU, must print exactly what
the bit-true Python model (fixedpoint.model) computes: a digest of the state after every step,
the outcome of a final run and the final state, for every built-in test problem.

A missing tool (compiler, QEMU, make) skips the target with the reason, except under CI=true,
where it fails: CI must run the emulated targets. Debian packages: scripts/test.sh installs them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from support import ROOT

from fixedpoint import firmware_vectors as vectors
from fixedpoint import targets

CROSS = sorted(targets.TARGETS)


def require(missing: list[str], what: str) -> None:
    if not missing:
        return
    reason = f"{what}: missing {', '.join(missing)}"
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason} (CI=true: the emulated targets must run)")
    print(reason)
    pytest.skip(reason)


@pytest.fixture(scope="module")
def cases():
    return vectors.load_cases()


@pytest.fixture(scope="module")
def expected(cases):
    return vectors.expected_output(cases)


@pytest.fixture(scope="module")
def build_root(tmp_path_factory):
    return tmp_path_factory.mktemp("firmware")


def body(output: str, target: str) -> str:
    """The cases' lines, after checking the first line names the target and the last says 0 failures."""
    lines = output.splitlines(keepends=True)
    assert lines and lines[0] == f"gfo-firmware {target}\n", output[:200]
    assert lines[-1] == "end 0\n", output[-400:]
    return "".join(lines[1:-1])


# ---- the vectors themselves -------------------------------------------------------------------


def test_header_is_rendered_from_the_stored_constants(cases):
    assert vectors.HEADER_PATH.read_text() == vectors.render_header(cases)


def test_the_cases_cover_cold_warm_saturated_and_both_models(cases, expected):
    by_name = {c.name: c for c in cases}
    track = by_name["paper_track"]
    # the trajectory: a different wrench at every tick, going once round the circle
    assert len(track.rows) > 50 and track.steps_per_row > 0
    assert len({tuple(r) for r in track.rows}) == len(track.rows) - 1  # theta = 0 and 2 pi coincide
    assert np.array_equal(track.rows[0], track.rows[-1])
    # the paraboloid, the pyramid and both dual maps (gfo_model 1, 2, 3, 4)
    assert {c.fixed.model for c in cases} == {1, 2, 3, 4} and any(not c.fixed.q_diagonal for c in cases)
    assert max(c.fixed.m for c in cases) == 10
    finals = {line.split()[1]: line for line in expected.splitlines() if line.startswith("case ")}
    assert set(finals) == set(by_name)
    statuses = [line.split()[1:] for line in expected.splitlines() if line.startswith("final ")]
    # all three outcomes occur: converged, max_steps, and a saturating run that says so
    assert {s[0] for s in statuses} == {"0", "1", "2"}
    assert all((s[0] == "2") == (int(s[2]) > 0) for s in statuses)


def test_paper_case_ends_at_the_optimum(cases, expected):
    """The firmware's forces mean something: the paper example's final state, scaled back to
    newtons, is Clarabel's optimum (an independent solver) to within the format's resolution."""
    reference = pytest.importorskip("circuit.reference")
    from circuit.problem import paper_example

    case = next(c for c in cases if c.name == "paper_cold")
    block = expected.split("case paper_cold")[1]
    state_line = next(line for line in block.splitlines() if line.startswith("state "))
    raw = np.array([int(w, 16) for w in state_line.split()[1:]], dtype=np.int64)
    raw = np.where(raw >= 2**31, raw - 2**32, raw)
    forces = raw[:9] * 2.0**-vectors.FRAC_BITS * case.force_unit
    optimum = reference.reference_solve(paper_example()).x
    # a few LSBs of the scaled format, in newtons (the map ends within a few LSBs of its fixed point)
    np.testing.assert_allclose(forces, optimum, rtol=0, atol=64 * 2.0**-vectors.FRAC_BITS * case.force_unit)


# ---- the builds and the runs --------------------------------------------------------------------


def run_host_firmware(build_root: Path) -> subprocess.CompletedProcess:
    require(
        [
            f"{tool} (Debian package {pkg})"
            for tool, pkg in (("make", "make"), ("cc", "gcc"))
            if shutil.which(tool) is None
        ],
        "host build",
    )
    build_dir = build_root / "host"
    if not (build_dir / "firmware").exists():
        targets.build("host", build_dir)
    return subprocess.run([str(build_dir / "firmware")], capture_output=True, text=True, timeout=60)


def test_host_firmware_matches_the_bit_true_model(build_root, expected):
    done = run_host_firmware(build_root)
    assert done.returncode == 0 and done.stderr == "", done.stderr  # UBSan reports go to stderr
    assert body(done.stdout, "host") == expected


@pytest.mark.parametrize("name", CROSS)
def test_target_firmware_is_bit_identical(name, build_root, expected):
    target = targets.TARGETS[name]
    require(target.missing_tools(), target.description)
    build_dir = targets.build(name, build_root / name)
    status, output = targets.run(name, build_dir / "firmware.elf", timeout=30)
    assert status == 0, output[-400:]
    printed = body(output, name)
    assert printed == body(run_host_firmware(build_root).stdout, "host")  # the same bits as x86-64
    assert printed == expected  # and as the bit-true model


@pytest.mark.parametrize("name", CROSS)
def test_target_exit_status_reaches_the_caller(name, build_root):
    """probe.elf ends with status 7: a failing firmware cannot pass for a good one."""
    target = targets.TARGETS[name]
    require(target.missing_tools(), target.description)
    build_dir = build_root / name
    if not (build_dir / "probe.elf").exists():
        targets.build(name, build_dir)
    status, output = targets.run(name, build_dir / "probe.elf", timeout=30)
    assert (status, output) == (7, f"gfo-probe {name}\n")


# The runtime helpers the core may call on each target (from libgcc): 64-bit multiply, 32-bit
# division and 64-bit shifts by a variable count on ARMv6-M, which has none of them as instructions
# (the shifts are the paraboloid's dual map's, by its scale e; on RV32 too), and everywhere the unsigned 64-bit
# division of that map (gfo_project_paraboloid's R = |w|^2 / mu; no 32-bit target divides 64 bits in
# one instruction). No floating point, no C library (memset or memcpy would need one).
_ARM_DIVISION = {"__aeabi_uldivmod"}
_ARMV6M = {"__aeabi_lmul", "__aeabi_idiv", "__aeabi_idivmod", "__aeabi_uidiv", "__aeabi_uidivmod"}
ALLOWED_HELPERS = {
    "m0plus": _ARMV6M | {"__aeabi_llsl", "__aeabi_llsr", "__aeabi_lasr"} | _ARM_DIVISION,
    "m3": _ARM_DIVISION,
    "m4": _ARM_DIVISION,
    "m7": _ARM_DIVISION,
    "rv32": {"__udivdi3", "__ashldi3", "__lshrdi3", "__ashrdi3"},  # rv32imac shifts 32 bits at most too
}


@pytest.mark.parametrize("name", CROSS)
def test_core_needs_no_library_beyond_the_known_helpers(name, build_root):
    target = targets.TARGETS[name]
    require(target.missing_tools(run=False), target.description)
    build_dir = build_root / name
    if not (build_dir / "gfo.o").exists():
        targets.build(name, build_dir)
    nm = target.compiler.replace("-gcc", "-nm")
    done = subprocess.run(
        [nm, "--undefined-only", "--format=just-symbols", str(build_dir / "gfo.o")],
        capture_output=True,
        text=True,
        check=True,
    )
    undefined = set(done.stdout.split())
    assert undefined <= ALLOWED_HELPERS.get(name, set()), undefined


@pytest.mark.parametrize("name", CROSS)
def test_footprint_table_is_up_to_date(name, build_root):
    """docs/footprint.md (scripts/footprint.py) states the core's -Os size that this build has, for
    the compiler version it names (another compiler gives other sizes: then it says so and skips)."""
    target = targets.TARGETS[name]
    require(target.missing_tools(run=False), target.description)
    doc = (ROOT / "docs" / "footprint.md").read_text()
    version = subprocess.run([target.compiler, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    if f"- `{target.compiler}`: {version}\n" not in doc:
        pytest.skip(f"docs/footprint.md was measured with another {target.compiler} than {version!r}")
    build_dir = build_root / name
    if not (build_dir / "gfo.o").exists():
        targets.build(name, build_dir)
    size = target.compiler.replace("-gcc", "-size")
    text, data, bss = (
        subprocess.run([size, str(build_dir / "gfo.o")], capture_output=True, text=True, check=True)
        .stdout.splitlines()[1]
        .split()[:3]
    )
    row = next(line for line in doc.splitlines() if line.startswith(f"| {name} | ") and " / " in line)
    assert row.split(" | ")[1] == f"{text} / {data} / {bss}", "rerun: python3 scripts/footprint.py"
