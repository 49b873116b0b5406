"""The ``gfonet`` command.

Exit status: 0 solved (or done), 1 not solved (the load cannot be held, the method did not
settle, saturated or failed; a failed output step), 2 bad input (a refused file, field, option or
output path: one line ``gfonet: error: <field>: <message>`` on stderr). With ``--json`` stdout
carries exactly one strict JSON object, errors included: ``{"status": "error", "error": {"field":
..., "message": ...}}``; a non-finite number is written as the string "inf", "-inf" or "nan".
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
import warnings
from dataclasses import asdict

import numpy as np

from circuit import limits
from circuit.errors import GfonetError, InputError
from circuit.problem import ProblemError, load_problem, paper_example
from gfonet import output
from gfonet.api import METHODS, NETWORK_CHOICES, check_network_choice, core_dual_by_default, solve

EXIT_SOLVED, EXIT_NOT_SOLVED, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3


def _report(problem, result):
    """The JSON report of a SolveResult; a method that proved infeasibility gives no forces."""
    head = {"status": result.status, "friction": result.friction, "method": result.method}
    if result.forces is None:
        return {
            **head,
            "forces": [],
            "force_norm": None,
            "residuals": {"equilibrium": None, "friction": None, "coulomb_slip_ratio_max": None},
            "message": result.message,
            **result.diagnostics,
        }
    x = np.ravel(result.forces)
    world = problem.object_forces(x)
    slip = problem.coulomb_ratio(x)
    return {
        **head,
        "forces": [
            {"local": result.forces[i].tolist(), "object": world[i].tolist(), "slip_ratio": float(slip[i])}
            for i in range(problem.m)
        ],
        "force_norm": float(np.linalg.norm(x)),
        "residuals": asdict(result.residuals),
        "message": result.message,
        **result.diagnostics,
    }


def _print_table(report):
    print(f"status   {report['status']}    method {report['method']}    friction {report['friction']}")
    if report.get("message"):
        print(f"         {report['message']}")
    if report.get("network"):
        momentum = {True: ", with momentum", False: ", without momentum"}.get(report.get("momentum"), "")
        print(f"         network {report['network']}{momentum}")
    if report.get("format"):
        print(f"         format {report['format']}   steps {report['steps']}   saturations {report['saturations']}")
    if report["force_norm"] is None:
        return
    slip = report["residuals"]["coulomb_slip_ratio_max"]
    print(f"{'contact':>7}  {'t1':>11} {'t2':>11} {'n':>11}  |  {'fx':>11} {'fy':>11} {'fz':>11}  slip ratio")
    for i, f in enumerate(report["forces"]):
        cells = " ".join(f"{v:11.6f}" for v in f["local"])
        world = " ".join(f"{v:11.6f}" for v in f["object"])
        print(f"{i + 1:>7}  {cells}  |  {world}  {float(f['slip_ratio']):10.4f}")
    r = report["residuals"]
    print(
        f"|x| = {report['force_norm']:.9f}   |Gx + f_ext| = {r['equilibrium']:.2e}   "
        f"friction violation = {r['friction']:.2e}   max Coulomb slip ratio = {float(slip):.4f}"
    )


def _load(args):
    """The problem of ``args.problem`` (the paper's example when absent), with ``--friction``."""
    problem = paper_example() if args.problem is None else load_problem(args.problem)
    if args.friction:
        try:
            problem = problem.with_friction(args.friction)
        except ValueError as err:
            raise ProblemError(f"--{err}") from None
    return problem


def strict(value):
    """``value`` with every non-finite float as the string 'inf', '-inf' or 'nan' and numpy
    scalars and arrays as plain Python, so that json.dumps(..., allow_nan=False) cannot fail."""
    if isinstance(value, dict):
        return {str(k): strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def print_json(value) -> None:
    print(json.dumps(strict(value), allow_nan=False))


@contextlib.contextmanager
def quiet_native():
    """Send what compiled code (LAPACK, solvers) writes to file descriptors 1 and 2 to /dev/null
    for the duration; Python's own streams are flushed first and kept."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


PROGRESS_AFTER_S = 2.0  # a run longer than this reports its progress on stderr


def _progress_printer(stream_fd: int):
    """progress(seconds, residual) for solve: one line on stderr per chunk once the run has taken
    PROGRESS_AFTER_S of wall time (written to the saved stream, past quiet_native)."""
    start = time.monotonic()

    def progress(seconds: float, residual: float) -> None:
        if time.monotonic() - start > PROGRESS_AFTER_S:
            os.write(stream_fd, f"settling: {seconds:.4g} s of circuit time, residual {residual:.2e}\n".encode())

    return progress


def cmd_solve(args):
    problem = _load(args)
    stderr = os.dup(2)
    try:
        with quiet_native():
            result = solve(
                problem,
                method=args.method,
                lam=args.lam,
                max_steps=args.max_steps,
                network=args.network,
                momentum=args.momentum,
                progress=_progress_printer(stderr),
            )
    finally:
        os.close(stderr)
    report = _report(problem, result)
    if args.json:
        print_json(report)
    else:
        _print_table(report)
    return EXIT_SOLVED if result.solved else EXIT_NOT_SOLVED


def cmd_example(args):
    try:
        problem = paper_example(args.friction)
    except ValueError as err:
        raise ProblemError(f"--{err}") from None
    print(json.dumps(problem.to_dict(), indent=2))
    return EXIT_SOLVED


def cmd_circuit(args):
    from circuit.diagram import fig1_diagram, inventory

    problem = _load(args)
    print(inventory(problem).table())
    print()
    print(fig1_diagram(problem).connection_table())
    return EXIT_SOLVED


def cmd_reproduce(args):
    from gfonet.reproduce import ReproduceError, reproduce

    output.check_folder(args.out, "--out", args.force)
    try:
        reproduce(args.out, progress=lambda message: print(message, file=sys.stderr, flush=True))
    except ReproduceError as err:
        print(f"gfonet: reproduce failed: {err}", file=sys.stderr)
        return EXIT_NOT_SOLVED
    print(f"wrote {args.out}/report.md, summary.json and figures")
    return EXIT_SOLVED


def cmd_codegen(args):
    from circuit.certificate import find_certificate
    from circuit.discrete import NoStableScheme
    from circuit.reference import ReferenceSolverError
    from fixedpoint.qformat import FormatError

    problem = _load(args)
    names = (f"{args.name}_problem.h", "main.c")
    out = output.check_folder(args.out, "--out", args.force, names if _c_name(args.name) else ())
    certificate = find_certificate(problem)
    if certificate is not None:  # nothing to scale by: the load has no admissible forces
        print(f"gfonet: codegen: cannot hold: {certificate.text()}", file=sys.stderr)
        return EXIT_NOT_SOLVED
    try:
        with quiet_native():
            code, network, refusal = _generated(problem, args)
    except FormatError as err:
        raise ProblemError(str(err)) from None
    except ReferenceSolverError as err:
        print(f"gfonet: codegen: no optimum to scale the problem by: {err}", file=sys.stderr)
        return EXIT_NOT_SOLVED
    except NoStableScheme as err:
        print(f"gfonet: codegen: {err}", file=sys.stderr)
        return EXIT_NOT_SOLVED
    if refusal:
        print(
            f"gfonet: codegen: the setups from the envelope were refused ({refusal}); generating the paper's "
            "network scaled and stepped at the reference optimum",
            file=sys.stderr,
        )
    out.mkdir(parents=True, exist_ok=True)
    for name, text in code.files.items():
        output.write_file(out / name, text, "--out", args.force)
    print(
        f"wrote {', '.join(str(out / name) for name in code.files)} ({code.fixed.format.name}, "
        f"{problem.friction.name}, {problem.m} contacts, {network})"
    )
    return EXIT_SOLVED


def _generated(problem, args):
    """(the generated code, which network it holds, why the setups from the envelope were refused
    or ""): ``--network`` as given; by default the dual map with momentum for the pyramid, else the
    improved network from the envelope, else the paper's network scaled and stepped at the
    reference optimum (the paraboloid's dual map only when asked for: see gfonet.api._fixed)."""
    from fixedpoint.codegen import generate
    from fixedpoint.core import default_momentum
    from fixedpoint.qformat import FormatError

    check_network_choice(args.network, "fixed", args.momentum)  # codegen sets the fixed method's core up
    if args.network == "tuned":
        return generate(problem, args.frac_bits, args.name), "paper network tuned at the optimum", ""
    dual_refusal = ""
    if args.network == "dual" or (args.network is None and core_dual_by_default(problem)):
        momentum = args.momentum is not False
        try:
            code = generate(problem, args.frac_bits, args.name, network="dual", momentum=momentum)
            return code, f"dual network{' with momentum' if momentum else ''}", ""
        except (FormatError, ProblemError) as err:
            if args.network == "dual":
                raise
            dual_refusal = f"the dual network's: {err}; "
    momentum = default_momentum(problem) if args.momentum is None else args.momentum
    with_momentum = " with momentum" if momentum else ""
    if args.network is not None:
        code = generate(problem, args.frac_bits, args.name, network=args.network, momentum=momentum)
        return code, f"{args.network} network{with_momentum}", ""
    try:
        code = generate(problem, args.frac_bits, args.name, network="improved", momentum=momentum)
        return code, f"improved network{with_momentum}", ""
    except FormatError as err:
        if args.momentum:
            raise FormatError(f"momentum: needs a network set up from the envelope, which is refused: {err}") from None
        refusal = f"{dual_refusal}the improved network's: {err}"
    return generate(problem, args.frac_bits, args.name), "paper network tuned at the optimum", refusal


def _c_name(name: str) -> bool:
    return name.isidentifier() and name.isascii()


def _positive(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 1 <= value <= limits.MAX_STEPS:
        raise argparse.ArgumentTypeError(f"must be an integer in 1..{limits.MAX_STEPS}, got {value}")
    return value


def _frac_bits(text):
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


class UsageError(InputError):
    """A command line argparse refused; ``field`` is the option or argument."""


class Parser(argparse.ArgumentParser):
    """argparse that raises UsageError (exit 2 through main, JSON under --json) instead of exiting."""

    def error(self, message):
        field = "command line"
        if message.startswith("argument "):
            field, _, message = message.removeprefix("argument ").partition(": ")
            field = field.split("/")[-1]
        elif "required" in message:
            field = message.rsplit(": ", 1)[-1].split(",")[0].strip()
        raise UsageError(f"{field}: {message}", field=field)


EPILOG = (
    "exit status: 0 solved, 1 not solved (cannot hold, not settled, saturated, failed), 2 bad input "
    '(--json: an error is {"status": "error", "error": {"field": ..., "message": ...}}). ' + limits.SUMMARY
)


def build_parser():
    from gfonet import __version__

    parser = Parser(
        prog="gfonet",
        description="Grasping-force optimisation with the Xia-Wang-Fok recurrent neural network.",
        epilog=EPILOG,
    )
    parser.add_argument("--version", action="version", version=f"gfonet {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    solve = sub.add_parser("solve", help="solve one problem file", epilog=EPILOG)
    solve.add_argument("problem", help="problem JSON file (limits below)")
    solve.add_argument("--friction", help="override the model: paraboloid, cone or pyramid:K")
    solve.add_argument(
        "--method",
        default="network",
        choices=METHODS,
        help="network: equation (4) in continuous time (default); discrete: its Euler map in float; "
        "reference: Clarabel; fixed: the C fixed-point core in its compiled format",
    )
    solve.add_argument(
        "--max-steps", type=_positive_int, default=None, help="step budget of --method fixed (default 100000)"
    )
    solve.add_argument(
        "--lam",
        type=_positive,
        default=1000.0,
        help="network gain 1/RC in 1/s (default 1000, as in the paper's Fig. 6)",
    )
    solve.add_argument(
        "--network",
        choices=NETWORK_CHOICES,
        default=None,
        help="--method network, discrete or fixed: set the network up from the data and the envelope alone "
        "(no solver; 'improved' whitens G and gives each contact its own force unit); for network and "
        "discrete, 'dual': the dual network (six integrators and a projection per contact, for Q = d I, "
        "q = 0; the cone as Coulomb's exact cone); for discrete and fixed, 'tuned': the paper's network scaled and stepped at the "
        "reference optimum (a solver first; the finest resolution at this one load); default: network and "
        "discrete run the dual network where it applies, else network, discrete and fixed the "
        "improved network where its setup exists (else network runs the problem as given, discrete and "
        "fixed tune their steps at the reference optimum)",
    )
    solve.add_argument(
        "--momentum",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="--method network, discrete or fixed: momentum and restart on the dual integrators (same "
        "equilibria, fewer steps; for network the dual network's second-order circuit); default: on "
        "wherever the network has it (the dual network always; the improved network's discrete map for "
        "the pyramid and the paraboloid, its fixed core for the pyramid up to 16 contacts)",
    )
    solve.add_argument("--json", action="store_true", help="print exactly one strict JSON object, errors too")
    solve.set_defaults(run=cmd_solve)

    example = sub.add_parser("example", help="print the paper's example as a problem file")
    example.add_argument("--friction", default="paraboloid", help="paraboloid (default), cone or pyramid:K")
    example.set_defaults(run=cmd_example)

    circuit = sub.add_parser("circuit", help="the Fig. 1 circuit of a problem: component inventory and wiring")
    circuit.add_argument("problem", nargs="?", help="problem JSON file (default: the paper's example)")
    circuit.add_argument("--friction", help="override the model: paraboloid, cone or pyramid:K")
    circuit.set_defaults(run=cmd_circuit)

    codegen = sub.add_parser("codegen", help="a C header of the scaled problem and an example main.c for the core")
    codegen.add_argument("problem", help="problem JSON file")
    codegen.add_argument("--friction", help="override the model: paraboloid or pyramid:K")
    codegen.add_argument("--out", default=".", help="output folder (default: the current one; created if missing)")
    codegen.add_argument("--force", action="store_true", help="overwrite existing output files")
    from fixedpoint.qformat import DEFAULT_FRAC_BITS

    codegen.add_argument(
        "--frac-bits",
        type=_frac_bits,
        default=DEFAULT_FRAC_BITS,
        help=f"fraction bits F of the format Q(31-F).F (default {DEFAULT_FRAC_BITS}, the core's default GFO_FRAC_BITS)",
    )
    codegen.add_argument("--name", default="grasp", help="prefix of the generated symbols (default grasp)")
    codegen.add_argument(
        "--network",
        choices=NETWORK_CHOICES,
        default=None,
        help="improved or paper: set the core up from the data and the design envelope alone (no solver; "
        "rails and the envelope test in the header); tuned: the paper's network scaled and stepped at the "
        "reference optimum (the finest resolution at this one load, no envelope); default: the improved "
        "network where that setup exists, else tuned",
    )
    codegen.add_argument(
        "--momentum",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="the core's momentum and restart on its dual integrators (docs/fixedpoint.md; pyramid, on a "
        "network set up from the envelope); default: on for the pyramid up to 16 contacts",
    )
    codegen.set_defaults(run=cmd_codegen)

    from gfonet.hardware_cli import add_commands as add_hardware_commands

    add_hardware_commands(sub)

    reproduce = sub.add_parser("reproduce", help="reproduce the paper's figures and report")
    reproduce.add_argument("--out", default="out/paper", help="output folder (default out/paper)")
    reproduce.add_argument("--force", action="store_true", help="write into a folder that already holds files")
    reproduce.set_defaults(run=cmd_reproduce)
    return parser


def _refuse(err: Exception, field: str, as_json: bool) -> None:
    message = " ".join(str(err).split())  # one line
    print(f"gfonet: error: {message}", file=sys.stderr)
    if as_json:
        print_json({"status": "error", "error": {"field": field, "message": message}})


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    as_json = "--json" in argv
    try:
        args = build_parser().parse_args(argv)
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")  # a user's streams carry answers, not library warnings
            return args.run(args)
    except GfonetError as err:
        _refuse(err, err.field, as_json)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader left (``gfonet ... | head``): nothing more to say to it
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_NOT_SOLVED
    except Exception as err:  # a bug: one line, not a traceback, and a status of its own
        _refuse(f"internal error: {type(err).__name__}: {err}", "internal", as_json)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
