"""Run the hardware commands without flags on seeded real grasps and print what happened.

    python scripts/hardware_sweep.py --count 50 [--first 0] [--seed 12] [--friction paraboloid pyramid:20]

For each grasp (``circuit.hardware.real_grasps.real_grasps``) and friction model, runs
``gfonet bom``, ``gfonet netlist --form opamp --run`` and ``gfonet tolerance`` (each with the
problem file only) through the CLI in this process, and sorts every run into: ok, cannot hold
(the correct answer for an unresistible load), refused (exit 1 or 2 with another message: listed),
internal (exit 3, a bug). Prints one table per command and model, the ngspice force error beside
the Monte Carlo's 99th percentile (the target: the first within the second), the settling
times, the share of Monte Carlo circuits holding under Coulomb friction, and the failures.
This is a study (minutes per grasp for the pyramid), not part of the test suite.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from circuit.hardware.real_grasps import real_grasps
from gfonet.cli import main

COMMANDS = {
    "bom": [],
    "netlist": ["--form", "opamp", "--run"],
    "tolerance": [],
}
CANNOT_HOLD = "this grasp cannot hold the load"
NUMBER = r"([0-9.eE+-]+|nan|inf)"


@dataclass
class Run:
    """One command on one grasp: exit code, classification, seconds, output, measured numbers."""

    grasp: str
    command: str
    code: int
    outcome: str
    seconds: float
    message: str
    numbers: dict = field(default_factory=dict)


def classify(code: int, out: str, err: str) -> tuple[str, str]:
    """(outcome, the line that explains it): ok, cannot hold, not settled (the command ran and
    reports circuits that have not settled or ngspice's circuit at rest away from the optimum, or
    Monte Carlo circuits that have not settled), refused (the design refused, exit 1 or 2), internal (exit 3)."""
    text = out + err
    if code == 0:
        return "ok", ""
    if CANNOT_HOLD in text:
        return "cannot hold", ""
    reported = ("Monte Carlo:", "not settled:", "not at the optimum:")
    if code == 1 and any(word in out for word in reported):
        line = next(line for line in out.splitlines() if any(word in line for word in reported))
        return "not settled", line.strip()[:200]
    lines = [line for line in err.splitlines() + out.splitlines() if line.strip()]
    explaining = [line for line in lines if line.startswith(("gfonet:", "error", "rail check")) or "FLAG" in line]
    message = (explaining or lines or ["(no output)"])[-1]
    return ("internal" if code == 3 else "refused"), message[:200]


def measured(command: str, out: str) -> dict:
    """The numbers the report compares: ngspice's force error and settling time, the Monte
    Carlo's 99 % force error and share holding under Coulomb."""
    found = {}
    if command == "netlist":
        match = re.search(rf"\|x - x\*\|/\|x\*\| = {NUMBER}; settling time .*?: {NUMBER} us", out)
        if match:
            found = {"spice_error": float(match.group(1)), "settle_us": float(match.group(2))}
    if command == "tolerance":
        match = re.search(rf"force error \|x - x\*\|/\|x\*\|\s+median {NUMBER}\s+95% {NUMBER}\s+99% {NUMBER}", out)
        if match:
            found["mc_p99"] = float(match.group(3))
        match = re.search(rf"holding under\s+Coulomb \(margin >= 0\): {NUMBER}%", out.replace("\n", " "))
        if match:
            found["holding"] = float(match.group(1)) / 100
        match = re.search(rf"circuits in {NUMBER} s", out)
        if match:
            found["mc_seconds"] = float(match.group(1))
    return found


def run_command(path: Path, command: str) -> tuple[int, str, str, float]:
    out, err = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([command, str(path), *COMMANDS[command]])
        except BaseException as exc:  # a traceback out of main is the worst outcome: keep it
            code = 3
            print(f"traceback: {type(exc).__name__}: {exc}", file=err)
    return code, out.getvalue(), err.getvalue(), time.perf_counter() - start


def sweep(count: int, seed: int, frictions: list[str], commands: list[str], workdir: Path, first: int = 0) -> list[Run]:
    """Grasps #first .. #count - 1 of each model (a long sweep can run in parts)."""
    runs = []
    for friction in frictions:
        for i, problem in enumerate(real_grasps(count, seed=seed, friction=friction)):
            if i < first:
                continue
            name = f"{friction} #{i} m={problem.m}"
            path = workdir / f"{friction.replace(':', '_')}_{i}.json"
            path.write_text(json.dumps(problem.to_dict()))
            for command in commands:
                code, out, err, seconds = run_command(path, command)
                outcome, message = classify(code, out, err)
                run = Run(name, command, code, outcome, seconds, message, measured(command, out))
                runs.append(run)
                print(f"{name:<26} {command:<9} {outcome:<11} {seconds:7.1f} s {run.numbers} {message}", flush=True)
    return runs


def report(runs: list[Run], frictions: list[str], commands: list[str]) -> str:
    lines = [
        "",
        "| model | command | ok | cannot hold | not settled | refused | internal | median s | max s |",
        "|---" * 9 + "|",
    ]
    for friction in frictions:
        for command in commands:
            mine = [r for r in runs if r.command == command and r.grasp.startswith(friction + " ")]
            kinds = ("ok", "cannot hold", "not settled", "refused", "internal")
            counts = {k: sum(r.outcome == k for r in mine) for k in kinds}
            times = sorted(r.seconds for r in mine) or [0.0]
            lines.append(
                f"| {friction} | {command} | {counts['ok']} | {counts['cannot hold']} | {counts['not settled']} | "
                f"{counts['refused']} | "
                f"{counts['internal']} | {times[len(times) // 2]:.1f} | {times[-1]:.1f} |"
            )
    lines += ["", "ngspice against the Monte Carlo (grasps where both ran):"]
    for friction in frictions:
        spice = {r.grasp: r.numbers for r in runs if r.command == "netlist" and "spice_error" in r.numbers}
        mc = {r.grasp: r.numbers for r in runs if r.command == "tolerance" and "mc_p99" in r.numbers}
        both = [g for g in spice if g in mc and g.startswith(friction + " ")]
        inside = [g for g in both if spice[g]["spice_error"] <= mc[g]["mc_p99"]]
        holding = [mc[g].get("holding", 0.0) for g in mc if g.startswith(friction + " ")]
        settle = sorted(spice[g]["settle_us"] for g in spice if g.startswith(friction + " ")) or [float("nan")]
        worst = max((spice[g]["spice_error"] / mc[g]["mc_p99"] for g in both), default=float("nan"))
        lines.append(
            f"  {friction}: ngspice error within the MC's 99% on {len(inside)}/{len(both)} (worst ratio "
            f"{worst:.3g}); settling {settle[0]:.0f} .. {settle[-1]:.0f} us; MC holding under Coulomb: min "
            f"{min(holding, default=float('nan')):.2%}, >= 99% on {sum(h >= 0.99 for h in holding)}/{len(holding)}"
        )
    failures = [r for r in runs if r.outcome in ("not settled", "refused", "internal")]
    if failures:
        lines += ["", "failures:"] + [f"  {r.grasp} {r.command}: {r.outcome}: {r.message}" for r in failures]
    return "\n".join(lines)


def main_sweep(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=50, help="grasps per friction model (default 50)")
    parser.add_argument("--first", type=int, default=0, help="skip the grasps before this one (default 0)")
    parser.add_argument("--seed", type=int, default=12)
    parser.add_argument("--friction", nargs="+", default=["paraboloid", "pyramid:20"])
    parser.add_argument("--commands", nargs="+", default=list(COMMANDS), choices=list(COMMANDS))
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        runs = sweep(args.count, args.seed, args.friction, args.commands, Path(tmp), args.first)
    print(report(runs, args.friction, args.commands))
    return 0 if all(r.outcome in ("ok", "cannot hold") for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main_sweep())
