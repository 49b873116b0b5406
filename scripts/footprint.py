"""Footprint and cost of the fixed-point core on the cross targets; writes docs/footprint.md.

    python3 scripts/footprint.py            # rewrites docs/footprint.md (about a minute)
    python3 scripts/footprint.py --print    # prints the table instead

What it measures, per target (fixedpoint/targets.py), for the -Os build and for -O2:

- code size (text, data, bss: GNU size, Berkeley format, where text includes read-only data) of
  the core alone (gfo.o, compiled as in the firmware: GFO_MAX_CONTACTS = 10, GFO_MAX_FACETS = 8),
  of its optional texts (gfo_messages.o) and of the linked test firmware (firmware.elf, with
  --gc-sections);
- static RAM of one solver instance, sizeof(gfo_solver), for GFO_MAX_CONTACTS = 3, 8, 16 and
  GFO_MAX_FACETS = 3 (the least gfo.h allows; enough for the paraboloid) or 20 (the paper's
  pyramid); the stack of gfo_run (GCC -fstack-usage);
- executed instructions per network step: bench.elf runs gfo_run for 1000 steps from the cold
  start on every built-in problem under QEMU with -icount shift=0 (virtual time = 1 ns per
  instruction, deterministic). RV32 reads minstret, which QEMU advances by one per instruction;
  Arm reads SysTick on the processor clock, converted to instructions by a calibration loop of
  known length (2 instructions per iteration) run in the same firmware;
- the libgcc helpers the core calls on each target and their code size in the firmware;
- a cold solve and a warm control tick of a real grasp (4 fingertips on a 5 cm sphere holding
  1 kg; paraboloid and pyramid:20 with the steps tuned at the optimum, pyramid:20 set up from the
  envelope without and with the core's momentum, and the pyramid's dual map without and with it)
  on Cortex-M4 and RV32: solve_bench.elf, with the constants the setup chooses, the steps of the
  warm tick from the bit-true model.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from circuit.friction import parse_friction
from circuit.problem import Contact, GraspProblem
from circuit.reference import reference_solve
from fixedpoint import targets
from fixedpoint.codegen import c_array, c_problem
from fixedpoint.constants import FixedPointProblem, prepare, prepare_from_envelope
from fixedpoint.core import deadband
from fixedpoint.dual_model import DualBitTrueModel, DualFixedProblem
from fixedpoint.dual_setup import DualSetup, design_dual
from fixedpoint.model import BitTrueModel
from fixedpoint.scaling import ScaledSetup

ROOT = Path(__file__).resolve().parents[1]
TARGETS_DIR = ROOT / "firmware_c" / "targets"
OUTPUT = ROOT / "docs" / "footprint.md"
OPTS = ("-Os", "-O2")
SOLVER_CONTACTS = (3, 8, 16)
SOLVER_FACETS = (3, 20)
WARNINGS = ("-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror")
# the footprint budget (Cortex-M4, m = 3): 4 kB of core text, 1 kB of RAM, 1500 instructions per step
TARGET_TEXT, TARGET_RAM, TARGET_INSTRUCTIONS = 4096, 1024, 1500
# the real grasp: targets for a cold solve and a warm tick on Cortex-M4
# (friction, network, momentum): network None is `prepare` (steps tuned at the optimum), "dual" the
# core's dual map (`design_dual`), another network name the envelope setup `prepare_from_envelope`
# (rails included); with or without the core's momentum
REAL_SETUPS = (
    ("paraboloid", None, False),
    ("pyramid:20", None, False),
    ("pyramid:20", "improved", False),
    ("pyramid:20", "improved", True),
    ("pyramid:20", "dual", False),
    ("pyramid:20", "dual", True),
    ("paraboloid", "dual", True),
)
REAL_TARGETS = ("m4", "rv32")
REAL_SEED, REAL_MU, REAL_RADIUS, REAL_MASS, GRAVITY = 20261215, 0.6, 0.05, 1.0, 9.81
TICK_DEGREES, TICK_ERROR, WARM_CAP, COLD_CAP = 1.0, 1e-4, 20_000, 100_000
TARGET_COLD, TARGET_WARM = 200_000, 20_000
FRAC_BITS = 24


def _tool(target, name: str) -> str:
    return target.compiler.replace("-gcc", f"-{name}")


def _output(command) -> str:
    return subprocess.run(command, capture_output=True, text=True, check=True).stdout


def berkeley_size(target, path: Path) -> tuple[int, int, int]:
    """(text, data, bss) in bytes."""
    line = _output([_tool(target, "size"), str(path)]).splitlines()[1].split()
    return int(line[0]), int(line[1]), int(line[2])


def _arch_flags(name: str) -> list[str]:
    """The ARCH flags of the Makefile for a target (asked from make, so they are not written twice)."""
    text = _output(
        ["make", "-s", "-C", str(TARGETS_DIR), f"TARGET={name}", "--eval=print-arch: ; @echo $(ARCH)", "print-arch"]
    )
    return text.split()


def solver_bytes(target, arch, contacts: int, facets: int, work: Path, type_name: str = "gfo_solver") -> int:
    """sizeof(type_name) (gfo_solver by default) for these limits, read from the symbol size of one
    instance."""
    source = work / "one_solver.c"
    source.write_text(f'#include "gfo.h"\n{type_name} gfo_fw_one_solver;\n')
    obj = work / f"one_{type_name}_{contacts}_{facets}.o"
    subprocess.run(
        [
            target.compiler,
            *WARNINGS,
            *arch,
            f"-DGFO_MAX_CONTACTS={contacts}",
            f"-DGFO_MAX_FACETS={facets}",
            f"-I{ROOT / 'firmware_c' / 'include'}",
            "-c",
            str(source),
            "-o",
            str(obj),
        ],
        check=True,
    )
    for line in _output([_tool(target, "nm"), "-S", str(obj)]).splitlines():
        if line.endswith(" gfo_fw_one_solver"):
            return int(line.split()[1], 16)
    raise RuntimeError(f"no solver symbol in {obj}")


def stack_bytes(name: str, opt: str, work: Path) -> dict[str, int]:
    """Stack frame per public function of the core (GCC -fstack-usage, in a build of its own with
    the Makefile's flags otherwise; gfo_step is inlined)."""
    build = targets.build(name, work / f"{name}{opt}-stack", opt=f"{opt} -fstack-usage")
    usage = {}
    for line in (build / "gfo.su").read_text().splitlines():
        where, size, _kind = line.split("\t")
        usage[where.rsplit(":", 1)[-1]] = int(size)
    return usage


def helpers(target, build: Path) -> dict[str, tuple[str, int]]:
    """The helpers gfo.o leaves undefined -> (the libgcc member that defines them, the member's
    code size in firmware.elf in bytes), read from the link map."""
    undefined = _output(
        [_tool(target, "nm"), "--undefined-only", "--format=just-symbols", str(build / "gfo.o")]
    ).split()
    member_of: dict[str, str] = {}
    size_of: dict[str, int] = {}
    member = None
    section = re.compile(r"^ \.text\S*\s+0x[0-9a-f]+\s+0x([0-9a-f]+)\s+\S*libgcc\.a\((\S+)\)$")
    symbol = re.compile(r"^\s+0x[0-9a-f]+\s+(\S+)$")
    for line in (build / "firmware.elf.map").read_text().splitlines():
        if match := section.match(line):
            member = match.group(2)
            size_of[member] = size_of.get(member, 0) + int(match.group(1), 16)
        elif member and (match := symbol.match(line)):
            member_of[match.group(1)] = member
        else:
            member = None
    return {name: (member_of.get(name, "?"), size_of.get(member_of.get(name, "?"), 0)) for name in sorted(undefined)}


TRACE_STEPS = 10
TRACED_CASES = ("paper_cold", "grasp10")  # m = 3 and m = 10


def traced_costs(name: str, opt: str, work: Path) -> dict[str, dict[str, float]]:
    """Exact instructions per step, per case: "core" (gfo_run and the static functions it calls)
    and each libgcc helper it calls. From QEMU's TB log (-d in_asm,exec,nochain: every
    executed translation block, and the instructions of each) of bench.elf with 10 steps."""
    build = targets.build(name, work / f"trace-{name}{opt}", opt=opt, extra=(f"BENCH_STEPS={TRACE_STEPS}",))
    log = work / f"trace-{name}{opt}.log"
    status, output = targets.run(
        name, build / "bench.elf", icount=True, timeout=120, extra=("-d", "in_asm,exec,nochain", "-D", str(log))
    )
    if status != 0:
        raise RuntimeError(f"traced bench on {name} ended with status {status}:\n{output}")
    cases = [line.split()[1] for line in output.splitlines() if line.startswith("bench ")]
    blocks: dict[int, int] = {}
    current: list[int] | None = None
    inside = False
    costs: list[dict[str, int]] = []
    address = re.compile(r"^0x([0-9a-f]+):")
    with log.open() as lines:
        for line in lines:
            if line.startswith("IN:"):
                current = []
            elif current is not None and (match := address.match(line)):
                current.append(int(match.group(1), 16))
            elif line.startswith("Trace "):
                pc = int(line.split("[", 1)[1].split("/")[1], 16)
                if current:
                    blocks[pc] = len(current)
                current = None
                function = line.rsplit("]", 1)[1].strip()
                # a gfo_run call: from its first block until the bench's own code runs again;
                # meanwhile the core's static functions (gfo_*) and libgcc's (__*)
                if function == "gfo_run" and not inside:
                    inside = True
                    costs.append({})
                elif inside and not (function.startswith("__") or function.startswith("gfo_")):
                    inside = False
                if inside:
                    key = function if function.startswith("__") else "core"
                    costs[-1][key] = costs[-1].get(key, 0) + blocks[pc]
    if len(costs) != len(cases):
        raise RuntimeError(f"trace of {name}: {len(costs)} gfo_run calls for {len(cases)} cases")
    return {case: {f: count / TRACE_STEPS for f, count in cost.items()} for case, cost in zip(cases, costs)}


def instruction_counts(name: str, build: Path) -> dict[str, tuple[int, int, int, float]]:
    """Per case: (m, facets, steps, instructions per step)."""
    status, output = targets.run(name, build / "bench.elf", icount=True, timeout=120)
    if status != 0:
        raise RuntimeError(f"bench on {name} ended with status {status}:\n{output}")
    per_count: float | None = None
    counts = {}
    for line in output.splitlines():
        words = line.split()
        if words[0] == "calibrate":
            iterations, count = int(words[1]), int(words[2])
            # RV32: the counter is minstret (instructions already); Arm: SysTick ticks
            per_count = 1.0 if name == "rv32" else 2 * iterations / count
        elif words[0] == "bench":
            if per_count is None:
                raise RuntimeError(f"bench on {name}: a count before the calibration line:\n{output}")
            m, facets, steps, count = (int(w) for w in words[2:6])
            counts[words[1]] = (m, facets, steps, count * per_count / steps)
    return counts


def real_grasp(friction: str) -> GraspProblem:
    """4 fingertips on a 5 cm sphere (inward normals, mu 0.6) holding a 1 kg object against gravity:
    the first seeded draw whose grasp resists the load."""
    rng = np.random.default_rng(REAL_SEED)
    while True:
        directions = rng.normal(size=(4, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        contacts = tuple(Contact.make(REAL_RADIUS * d, -d, REAL_MU) for d in directions)
        problem = GraspProblem(contacts, np.array([0, 0, GRAVITY * REAL_MASS, 0, 0, 0]), parse_friction(friction))
        if reference_solve(problem).success:
            return problem


def tick_wrench(wrench: np.ndarray) -> np.ndarray:
    """The next tick's load: the force turned by TICK_DEGREES about the x axis."""
    a = np.radians(TICK_DEGREES)
    turn = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    return np.concatenate([turn @ wrench[:3], wrench[3:]])


def real_label(friction: str, network: str | None, momentum: bool) -> str:
    """The setup's name in the tables and in solve_bench's output (no spaces)."""
    return friction + ("" if network is None else f"/{network}") + ("+momentum" if momentum else "")


def real_setup(physical: GraspProblem, network: str | None, momentum: bool):
    """(setup, raw constants, bit-true model) of one row of REAL_SETUPS."""
    setup: ScaledSetup | DualSetup
    fixed: FixedPointProblem | DualFixedProblem
    if network is None:
        setup, fixed = prepare(physical, FRAC_BITS)
    elif network == "dual":
        setup = design_dual(physical, FRAC_BITS, momentum)
        fixed = setup.fixed
    else:
        setup, fixed = prepare_from_envelope(physical, FRAC_BITS, network, momentum)
    model_class = DualBitTrueModel if isinstance(fixed, DualFixedProblem) else BitTrueModel
    return setup, fixed, model_class(fixed, setup.limits)


def real_case(friction: str, network: str | None = None, momentum: bool = False) -> dict:
    """The grasp's constants and schedule, and what the bit-true model says of it: the cold
    solve's steps, and the steps a warm tick needs to bring the forces within TICK_ERROR
    (relative, largest component) of the new load's optimum."""
    physical = real_grasp(friction)
    setup, fixed, model = real_setup(physical, network, momentum)
    fmt, scaling = fixed.format, setup.scaling
    cold, warm = (fmt.quantise(scaling.wrench(w)) for w in (physical.wrench, tick_wrench(physical.wrench)))
    model.set_wrench(cold)
    info = model.run(COLD_CAP, deadband(fixed))
    target = np.asarray(reference_solve(physical.with_wrench(tick_wrench(physical.wrench))).x)
    model.set_wrench(warm)
    warm_steps = 0
    while warm_steps < WARM_CAP:
        model.run(1, 0)
        warm_steps += 1
        forces = scaling.forces(fmt.to_real(model.x[0]))
        if np.abs(forces - target).max() <= TICK_ERROR * np.abs(target).max():
            break
    return {
        "friction": real_label(friction, network, momentum),
        "fixed": fixed,
        "limits": setup.limits,
        "cold": cold,
        "warm": warm,
        "tolerance": deadband(fixed),
        "model_cold_steps": int(info.steps[0]),
        "warm_steps": warm_steps,
        "warm_reached": warm_steps < WARM_CAP,
    }


def real_header(cases) -> str:
    out = ["/* The real grasps of solve_bench.c, written by scripts/footprint.py. */", ""]
    rows = []
    for i, case in enumerate(cases):
        prefix = f"fw_real{i}"
        out.append(c_array(f"{prefix}_cold", case["cold"]))
        out.append(c_array(f"{prefix}_warm", case["warm"]))
        out += c_problem(prefix, case["fixed"], case["limits"])
        rows.append(
            f'    {{"{case["friction"]}", &{prefix}_problem, {prefix}_cold, {prefix}_warm, {COLD_CAP}u, '
            f"{case['tolerance']}, {case['warm_steps']}u}},"
        )
    out += [f"#define FW_REAL_COUNT {len(cases)}", "static const fw_real fw_real_grasps[FW_REAL_COUNT] = {"]
    return "\n".join(out + rows + ["};", ""])


def real_counts(name: str, cases, work: Path) -> dict[str, dict[str, tuple[int, int, float]]]:
    """Per grasp, "cold" and "warm": (status, steps, executed instructions) on the target (-Os)."""
    build = work / f"real-{name}"
    build.mkdir(parents=True, exist_ok=True)
    (build / "real_grasps.h").write_text(real_header(cases))
    limits = f"CORE_LIMITS=-DGFO_MAX_CONTACTS=4 -DGFO_MAX_FACETS={max(c['fixed'].facets for c in cases)}"
    targets.build(name, build, opt="-Os", extra=(limits, str((build / "solve_bench.elf").resolve())))
    status, output = targets.run(name, build / "solve_bench.elf", icount=True, timeout=600)
    if status != 0:
        raise RuntimeError(f"solve_bench on {name} ended with status {status}:\n{output}")
    per_count = 1.0
    counts: dict[str, dict[str, tuple[int, int, float]]] = {}
    for line in output.splitlines():
        words = line.split()
        if words[0] == "calibrate":
            per_count = 1.0 if name == "rv32" else 2 * int(words[1]) / int(words[2])
        elif words[0] in ("cold", "warm"):
            counts.setdefault(words[1], {})[words[0]] = (int(words[2]), int(words[3]), int(words[4]) * per_count)
    return counts


def tool_versions() -> dict[str, str]:
    """First line of `--version` of every compiler and QEMU the targets use."""
    tools = sorted({tool for t in targets.TARGETS.values() for tool in (t.compiler, t.qemu)})
    return {tool: _output([tool, "--version"]).splitlines()[0] for tool in tools}


def measure(names) -> dict:
    results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name in names:
            target = targets.TARGETS[name]
            arch = _arch_flags(name)
            entry: dict[str, Any] = {"description": target.description, "arch": arch, "opts": {}}
            for opt in OPTS:
                build = targets.build(name, work / f"{name}{opt}", opt=opt)
                entry["opts"][opt] = {
                    "core": berkeley_size(target, build / "gfo.o"),
                    "messages": berkeley_size(target, build / "gfo_messages.o"),
                    "firmware": berkeley_size(target, build / "firmware.elf"),
                    "stack": stack_bytes(name, opt, work),
                    "helpers": helpers(target, build),
                    "counts": instruction_counts(name, build),
                    "traced": traced_costs(name, opt, work),
                }
            entry["problem_bytes"] = solver_bytes(target, arch, 3, 3, work, "gfo_problem")
            entry["solver"] = {
                (m, k): solver_bytes(target, arch, m, k, work) for m in SOLVER_CONTACTS for k in SOLVER_FACETS
            }
            results[name] = entry
        cases = [real_case(*setup) for setup in REAL_SETUPS]
        results["real"] = {
            "cases": cases,
            "counts": {n: real_counts(n, cases, work) for n in REAL_TARGETS if n in names},
        }
    return results


def _verdict(ok: bool) -> str:
    return "meets it" if ok else "**misses it**"


def render(results) -> str:
    real = results.pop("real")
    names = list(results)
    out = [
        "# Footprint and cost of the fixed-point core on microcontrollers",
        "",
        "Written by `scripts/footprint.py` (do not edit by hand; rerun it: `python3 scripts/footprint.py`).",
        "Toolchains: `arm-none-eabi-gcc`, `riscv64-unknown-elf-gcc` (Debian packages gcc-arm-none-eabi,",
        "gcc-riscv64-unknown-elf), QEMU (qemu-system-arm, qemu-system-misc). Builds: `firmware_c/targets/Makefile`",
        "(`make TARGET=<target> OPT=<opt>`), flags `-std=c99 -pedantic -Wall -Wextra -Werror`, Thumb, soft float.",
        "",
    ]
    out += ["Tool versions (the sizes and counts below hold for exactly these):", ""]
    out += [f"- `{tool}`: {version}" for tool, version in tool_versions().items()]
    out += ["", "| target | flags |", "|---|---|"]
    out += [f"| {n} ({results[n]['description']}) | `{' '.join(results[n]['arch'])}` |" for n in names]

    m4 = results.get("m4")
    if m4:
        core_text = m4["opts"]["-Os"]["core"][0]
        ram = m4["solver"][(3, 3)]
        per_step = m4["opts"]["-Os"]["counts"]["paper_cold"][3]
        per_step_o2 = m4["opts"]["-O2"]["counts"]["paper_cold"][3]
        out += [
            "",
            "## The budget (Cortex-M4, m = 3, the paper's example)",
            "",
            "| quantity | target | measured | |",
            "|---|---|---|---|",
            f"| core text (-Os, includes read-only data) | <= {TARGET_TEXT} B | {core_text} B | "
            f"{_verdict(core_text <= TARGET_TEXT)} |",
            f"| one solver instance, GFO_MAX_CONTACTS = 3, GFO_MAX_FACETS = 3 | <= {TARGET_RAM} B | {ram} B | "
            f"{_verdict(ram <= TARGET_RAM)} |",
            f"| executed instructions per network step (-Os) | <= {TARGET_INSTRUCTIONS} | {per_step:.0f} | "
            f"{_verdict(per_step <= TARGET_INSTRUCTIONS)} |",
            f"| executed instructions per network step (-O2) | <= {TARGET_INSTRUCTIONS} | {per_step_o2:.0f} | "
            f"{_verdict(per_step_o2 <= TARGET_INSTRUCTIONS)} |",
        ]

    out += render_real(real)
    out += [
        "",
        "## Code size (bytes: text / data / bss)",
        "",
        "The core alone is `gfo.o`; `gfo_messages.o` holds the texts of the error codes and statuses",
        "(gfo_error_message, gfo_status_message), which a firmware that reports codes only does not link;",
        "the test firmware is `firmware.elf` (core, texts, our startup, the built-in problems (vectors.h)",
        "as const data, libgcc helpers; the stack, at the top of RAM, is not in bss).",
        "",
        "| target | core -Os | core -O2 | texts -Os | texts -O2 | firmware -Os | firmware -O2 |",
        "|---|---|---|---|---|---|---|",
    ]
    for n in names:
        o = results[n]["opts"]
        parts = ("core", "messages", "firmware")
        cells = [" / ".join(str(v) for v in o[opt][part]) for part in parts for opt in OPTS]
        out.append(f"| {n} | " + " | ".join(cells) + " |")

    out += [
        "",
        "## Static RAM of one solver instance (sizeof(gfo_solver), bytes)",
        "",
        "The state, the wrench, a work vector, the rows' 64-bit starting values (x_bias, x_start,",
        "z_bias), the z rows' rail words and the snapshot of the state for the cycle test (gfo_run's",
        "rule (b)); the problem's constants stay in flash (const), the gfo_problem struct that points to",
        f"them is {results[names[0]]['problem_bytes']} bytes on these 32-bit targets. The multiplier array"
        " and its snapshot are",
        "GFO_MAX_CONTACTS x GFO_MAX_FACETS words each, so the facet limit dominates for pyramids.",
        "",
        "| target | " + " | ".join(f"m = {m}, K = {k}" for m in SOLVER_CONTACTS for k in SOLVER_FACETS) + " |",
        "|---|" + "---|" * (len(SOLVER_CONTACTS) * len(SOLVER_FACETS)),
    ]
    for n in names:
        out.append(
            f"| {n} | "
            + " | ".join(str(results[n]["solver"][(m, k)]) for m in SOLVER_CONTACTS for k in SOLVER_FACETS)
            + " |"
        )
    out += [
        "",
        "Stack of the calls (GCC `-fstack-usage`, bytes; the step is inlined into gfo_run):",
        "",
        "| target | gfo_run -Os | gfo_run -O2 | gfo_init -Os | gfo_init -O2 |",
        "|---|---|---|---|---|",
    ]
    for n in names:
        o = results[n]["opts"]
        out.append(
            f"| {n} | {o['-Os']['stack'].get('gfo_run', '-')} | {o['-O2']['stack'].get('gfo_run', '-')} | "
            f"{o['-Os']['stack'].get('gfo_init', '-')} | {o['-O2']['stack'].get('gfo_init', '-')} |"
        )

    cases = list(next(iter(results.values()))["opts"]["-Os"]["counts"])
    out += [
        "",
        "## Executed instructions per network step",
        "",
        "One gfo_run of 1000 steps from the cold start (tolerance 0, so all 1000 run), call overhead",
        "included, divided by 1000. Deterministic: QEMU `-icount shift=0`; RV32 counts with minstret,",
        "Arm with SysTick on the processor clock (25 MHz on MPS2, 16 MHz on the micro:bit: 40 and 62.5",
        "instructions per tick, measured by the calibration loop, so a count is exact to 1 tick = at most",
        "0.07 instructions per step). Rerun one target by hand:",
        "`python3 fixedpoint/targets.py run m4 bench`.",
        "",
        "| case | m | K | " + " | ".join(f"{n} {opt}" for n in names for opt in OPTS) + " |",
        "|---|---|---|" + "---|" * (len(names) * len(OPTS)),
    ]
    for case in cases:
        m, facets = results[names[0]]["opts"]["-Os"]["counts"][case][:2]
        out.append(
            f"| {case} | {m} | {facets} | "
            + " | ".join(f"{results[n]['opts'][opt]['counts'][case][3]:.0f}" for n in names for opt in OPTS)
            + " |"
        )

    out += [
        "",
        "## Runtime helpers the core calls, and what they cost",
        "",
        "Undefined symbols of `gfo.o`, the libgcc member that defines each, and the member's code size",
        "in the firmware (bytes; a member can hold several helpers).",
        "",
        "| target | -Os | -O2 |",
        "|---|---|---|",
    ]
    for n in names:
        o = results[n]["opts"]
        cells = [
            ", ".join(f"`{h}` ({member}, {size} B)" for h, (member, size) in o[opt]["helpers"].items()) or "none"
            for opt in OPTS
        ]
        out.append(f"| {n} | " + " | ".join(cells) + " |")
    out += [
        "",
        "Executed instructions per step inside the core and inside each helper, exact: QEMU's",
        f"translation-block log (`-d in_asm,exec,nochain`, {TRACE_STEPS} steps of bench.elf built with",
        f"`BENCH_STEPS={TRACE_STEPS}`), every executed block weighted by its instruction count, from",
        "gfo_run's entry to its return (this includes the call overhead, spread over 10 steps, so it is a",
        "little above the 1000-step count above).",
        "",
        "| target | case | core | helpers | total |",
        "|---|---|---|---|---|",
    ]
    for n in names:
        for opt in OPTS:
            for case in TRACED_CASES:
                cost = results[n]["opts"][opt]["traced"][case]
                helper_text = ", ".join(f"`{h}` {c:.0f}" for h, c in sorted(cost.items()) if h != "core") or "none"
                out.append(
                    f"| {n} {opt} | {case} (m = {results[n]['opts'][opt]['counts'][case][0]}) | "
                    f"{cost['core']:.0f} | {helper_text} | {sum(cost.values()):.0f} |"
                )
    return "\n".join(out) + "\n"


def render_real(real) -> list[str]:
    out = [
        "",
        "## A real grasp: cold solve and warm tick",
        "",
        f"4 fingertips on a {REAL_RADIUS * 100:.0f} cm sphere (seeded, mu = {REAL_MU}) holding {REAL_MASS:g} kg "
        "against gravity, m = 4, with the constants and steps `fixedpoint.constants.prepare` chooses",
        "(model name alone), or set up from the design envelope alone (`prepare_from_envelope`, rails",
        "included: `/improved`; the dual map (pyramid and paraboloid), `fixedpoint.dual_setup.design_dual`: `/dual`),",
        "with the core's momentum (`+momentum`, docs/fixedpoint.md) (Q7.24). Cold: one gfo_run from the",
        f"cold start to the convergence test (tolerance = `deadband`), at most {COLD_CAP} steps. Warm tick:",
        f"the load turned by {TICK_DEGREES:g} degree, from the converged state, as many steps as the bit-true",
        f"model needs to bring the forces within {TICK_ERROR:g} (relative, largest component) of the new",
        "load's optimum (Clarabel); executed instructions measured as above",
        f"(-Os, QEMU -icount). Targets on Cortex-M4: cold <= {TARGET_COLD:,}, warm <= {TARGET_WARM:,}.",
        "",
        "| model | steps cold (C / model) | steps warm | "
        + " | ".join(f"{n} cold | {n} warm" for n in real["counts"])
        + " |",
        "|---|---|---|" + "---|---|" * len(real["counts"]),
    ]
    for case in real["cases"]:
        friction = case["friction"]
        first = next(iter(real["counts"].values()))[friction]
        warm = f"{case['warm_steps']}" + ("" if case["warm_reached"] else f" (not within {TICK_ERROR:g})")
        cells = []
        for n, counts in real["counts"].items():
            cold_i, warm_i = counts[friction]["cold"][2], counts[friction]["warm"][2]
            if n == "m4":
                cells += [
                    f"{cold_i:,.0f} ({_verdict(cold_i <= TARGET_COLD)})",
                    f"{warm_i:,.0f} ({_verdict(warm_i <= TARGET_WARM)})",
                ]
            else:
                cells += [f"{cold_i:,.0f}", f"{warm_i:,.0f}"]
        status = {0: "", 1: ", max steps", 2: ", saturated", 3: ", outside"}[first["cold"][0]]
        out.append(
            f"| {friction} | {first['cold'][1]}{status} / {case['model_cold_steps']} | {warm} | "
            + " | ".join(cells)
            + " |"
        )
    return out


def main(argv) -> int:
    missing = sorted({tool for t in targets.TARGETS.values() for tool in t.missing_tools()})
    if missing:
        print("cannot measure: missing " + ", ".join(missing), file=sys.stderr)
        return 1
    text = render(measure(list(targets.TARGETS)))
    if "--print" in argv:
        print(text, end="")
    else:
        OUTPUT.write_text(text)
        print(f"wrote {OUTPUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
