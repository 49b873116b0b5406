"""The hardware subcommands of ``gfonet``: ``bom``, ``tolerance`` and ``netlist``.

``gfonet.cli`` calls ``add_commands(subparsers)``; each command's ``run(args)`` returns the exit
code and raises ``ProblemError`` for bad input (the CLI prints ``gfonet: error: ...``, exit 2).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from circuit import limits
from circuit.hardware.components import FRICTION_MARGIN
from circuit.hardware.parts import AD633, DIODE_REVERSE_CURRENT, OPA4192
from circuit.problem import PAPER_DURATION, ProblemError, load_problem, paper_wrench_at
from gfonet import output

EXIT_OK, EXIT_FAILED = 0, 1
# tolerance: the share of Monte Carlo circuits that must settle for exit 0 (the yield a build is
# judged by, the same 99 % as the share that must hold under Coulomb friction)
MIN_SETTLED = 0.99


def _number(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _share(text: str) -> float:
    value = _number(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"a share must lie in [0, 1], got {text!r}")
    return value


def _add_scaling(parser):
    parser.add_argument("problem", help="problem JSON file")
    parser.add_argument("--lam", type=_number, default=1000.0, help="integrator gain 1/RC in 1/s (default 1000)")
    parser.add_argument(
        "--volts-per-newton", type=_number, help="signal scale a in V/N (default: chosen for the grasp's load envelope)"
    )
    parser.add_argument("--rail", type=_number, default=12.0, help="op-amp output swing +-V (default 12)")
    parser.add_argument(
        "--capacitor", type=_number, help="integrator C in F (default: the E12 value that fits every weight)"
    )
    parser.add_argument(
        "--friction-margin",
        type=_number,
        default=FRICTION_MARGIN,
        help=f"design the forces for mu reduced by this share, so the built circuit holds (default {FRICTION_MARGIN:g})",
    )
    parser.add_argument("--series", default="E96", help="resistor E-series: E12, E24, E48, E96 (default E96)")
    parser.add_argument("--friction", help="override the problem's model: paraboloid, cone or pyramid:K")
    parser.add_argument(
        "--network",
        default="auto",
        choices=["auto", "improved", "paper"],
        help="improved: the improved network's weights where its envelope setup exists, else the paper's "
        "(said in a note); paper: the paper's weights; auto (default): paper for the paraboloid, improved else",
    )


def _answering_cannot_hold(command):
    """``command`` with "this grasp cannot hold the load" as an answer (exit 1, like ``solve``), not
    as bad input."""

    def run(args):
        from circuit.hardware.components import CannotHold

        try:
            return command(args)
        except CannotHold as err:
            message = " ".join(str(err).split())
            print(f"gfonet: {message}", file=sys.stderr)
            if getattr(args, "json", False):
                print(json.dumps({"status": "cannot hold", "error": {"field": "problem", "message": message}}))
            return EXIT_FAILED

    return run


def _design(args, strict=True):
    from circuit.hardware.components import Scaling, design
    from circuit.hardware.tolerance import design_report

    scaling = Scaling(
        lam=args.lam,
        volts_per_newton=args.volts_per_newton,
        rail=args.rail,
        capacitor=args.capacitor,
        friction_margin=args.friction_margin,
    )
    problem = load_problem(args.problem)
    if args.friction:
        try:
            problem = problem.with_friction(args.friction)
        except ValueError as err:
            raise ProblemError(f"--{err}") from None
    # the circuit commands bound the size by their contacts (below), not by the integrators
    limits.check_simulated(problem.state_size, problem.mu, "problem", max_state=None)
    limits.check_size(problem.m, limits.MAX_CIRCUIT_CONTACTS, "contacts", "contacts (for the circuit commands)")
    d = design(problem, scaling, args.series, strict=strict, network=args.network)
    print(design_report(d), file=sys.stderr if getattr(args, "json", False) else sys.stdout)
    return d


def cmd_bom(args):
    from circuit.hardware.components import bom_csv, bom_table, rail_check

    if args.csv:
        output.check_file(args.csv, "--csv", args.force)
    d = _design(args)
    print(bom_table(d))
    if args.load == "paper":
        report = rail_check(d, wrench=paper_wrench_at, t_end=PAPER_DURATION)
        what = "the paper's moving load over one circle"
    else:
        report = d.rail_report or rail_check(d)
        what = "the problem's load, 600 time constants"
    print()
    print(f"rail check ({what}, from zero):")
    print(report.text())
    if args.csv:
        output.write_file(args.csv, bom_csv(d), "--csv", args.force)
        print(f"wrote {args.csv}")
    return EXIT_OK if report.ok else EXIT_FAILED


def cmd_netlist(args):
    from circuit.hardware.spice import SpiceError, netlist

    if args.out is None and not args.run_ngspice:
        raise ProblemError("--out: required unless --run is given")
    if args.out is None and args.form == "kicad":
        raise ProblemError("--out: required for --form kicad")
    if args.out is not None:
        output.check_file(args.out, "--out", args.force)
    d = _design(args, strict=args.form != "behavioural")
    if args.form == "kicad":
        from circuit.hardware.kicad import kicad_netlist

        output.write_file(args.out, kicad_netlist(d), "--out", args.force)
        print(f"wrote {args.out} (KiCad netlist: open it in Pcbnew with File > Import > Netlist)")
        return EXIT_OK
    from circuit.hardware.components import nominal_parts

    parts = nominal_parts(d, rounded=args.rounded, opamp_gain=args.opamp_gain)
    length = _netlist_length(d, parts, args)
    text = netlist(d, args.form, t_end=length / d.scaling.lam, load=args.load, parts=parts)
    if args.out is not None:
        output.write_file(args.out, text, "--out", args.force)
        print(f"wrote {args.out} ({args.form} form, {len(text.splitlines())} lines)")
    if not args.run_ngspice:
        return EXIT_OK
    try:
        result, comparison = _run_until_settled(d, text, args, parts, length)
    except SpiceError as err:
        print(f"gfonet: ngspice: {err}", file=sys.stderr)
        return EXIT_FAILED
    x = d.forces(result.final[: 3 * d.problem.m])
    print(f"ngspice ran in {result.seconds:.2f} s, {len(result.t)} time points; final forces (N):")
    print(" ".join(f"{v:.9f}" for v in x))
    if comparison is None:
        return EXIT_OK
    print(comparison.text())
    return EXIT_OK if comparison.solved else EXIT_FAILED


# The default ngspice run under a constant load lasts PREDICTION_MARGIN times the settling time of
# the Python model of the same circuit (its parts as in the netlist), at least DEFAULT_SETTLE and
# at most the model's own longest run; a circuit the model does not see settle runs LONGEST_RUN.
PREDICTION_MARGIN = 1.5
# time constants: netlist --run lengthens a shorter run that has not settled up to this (4000 left
# pyramid:20 real grasp #26 unsettled: its model settles in 1290 RC, its ngspice circuit at 3900)
LONGEST_RUN = 16000.0
SPICE_TIMEOUT = 120.0  # s of ngspice for the default run of 600 time constants, at least
SPICE_SECONDS_PER_STATE = 2.0  # ... and per integrator (measured: 80 s of CPU for 190 integrators)


def _netlist_length(d, parts, args) -> float:
    """The transient's length in time constants: --t-end, else one circle of the paper's load, else
    for --run under a constant load the Python model's prediction, else DEFAULT_SETTLE."""
    from circuit.hardware.spice import DEFAULT_SETTLE

    if args.t_end is not None:
        return args.t_end * d.scaling.lam
    if args.load == "paper":
        return PAPER_DURATION * d.scaling.lam
    return _run_length(d, parts) if args.run_ngspice else DEFAULT_SETTLE


def _run_length(d, parts) -> float:
    """Time constants for ngspice to run, from the Python model of the same circuit, with a note
    when the run is longer than DEFAULT_SETTLE."""
    from circuit.hardware.spice import DEFAULT_SETTLE
    from circuit.hardware.tolerance import run_batch

    _, settled, settle_time, _, how = run_batch(d, parts.batch_of_one())
    if not settled[0]:
        print(
            f"note: the Python model of this circuit has not settled within {how.max_time:g} RC; "
            f"ngspice runs {LONGEST_RUN:g} RC"
        )
        return LONGEST_RUN
    length = min(max(PREDICTION_MARGIN * math.ceil(settle_time[0]), DEFAULT_SETTLE), how.max_time)
    if length > DEFAULT_SETTLE:
        print(f"note: the Python model of this circuit settles in {settle_time[0]:.0f} RC; ngspice runs {length:g} RC")
    return length


def _run_until_settled(d, text, args, parts, length: float):
    """Run the netlist of ``length`` time constants; under a constant load with the default length,
    run it again four times longer (up to LONGEST_RUN time constants) while it has not settled.
    Returns the last run and its comparison with the optimum (None under the paper's moving load)."""
    from circuit.hardware.spice import against_optimum, netlist, run

    result = run(d, text, timeout=_spice_timeout(d, length))
    if args.load != "constant":
        return result, None
    comparison = against_optimum(d, result)
    while args.t_end is None and not comparison.settled and length < LONGEST_RUN:
        length = min(4 * length, LONGEST_RUN)
        print(f"note: not settled; ngspice again for {length:g} time constants", flush=True)
        longer = netlist(d, args.form, t_end=length / d.scaling.lam, load=args.load, parts=parts)
        result = run(d, longer, timeout=_spice_timeout(d, length))
        comparison = against_optimum(d, result)
    return result, comparison


def _spice_timeout(d, length: float) -> float:
    """The wall-clock budget of an ngspice run of ``length`` time constants: as long per time
    constant as the default run's, which grows with the number of integrators."""
    from circuit.hardware.spice import DEFAULT_SETTLE

    default = max(SPICE_TIMEOUT, SPICE_SECONDS_PER_STATE * d.problem.state_size)
    return default * length / DEFAULT_SETTLE


def cmd_tolerance(args):
    from circuit.hardware.tolerance import Tolerances, histogram_png, monte_carlo, sensitivity

    if args.png:
        output.check_file(args.png, "--png", args.force)
    d = _design(args)
    tol = Tolerances(
        resistor=args.resistor_tolerance,
        capacitor=args.capacitor_tolerance,
        opamp_gain_min=args.opamp_gain_min,
        opamp_gain_max=args.opamp_gain_max,
        opamp_offset=args.opamp_offset,
        multiplier_gain=args.multiplier_gain,
        multiplier_offset=args.multiplier_offset,
        diode_leakage=args.diode_leakage,
    )
    progress = (lambda message: print(message, file=sys.stderr, flush=True)) if not args.quiet else None
    result = monte_carlo(d, tol, args.samples, seed=args.seed, progress=progress)
    if args.json:
        print(json.dumps(result.summary()))
    else:
        print(result.text())
    if args.png:
        output.write_with(args.png, lambda path: histogram_png(result, path), "--png", args.force)
        print(f"wrote {args.png}", file=sys.stderr)
    if args.sensitivity:
        print(sensitivity(d, tol, samples=args.sensitivity, seed=args.seed).text())
    code = EXIT_OK if result.settled_share >= args.min_settled else EXIT_FAILED
    if result.settled_share < 1.0:
        print(
            f"note: {1 - result.settled_share:.2%} of the circuits had not settled within {result.max_time:.4g} RC "
            f"(exit {code}: --min-settled {args.min_settled:g})",
            file=sys.stderr,
        )
    return code


def add_commands(subparsers) -> None:
    """Register ``bom``, ``netlist`` and ``tolerance`` on an argparse subparsers object."""
    bom = subparsers.add_parser("bom", help="component values, bill of materials and rail check")
    _add_scaling(bom)
    bom.add_argument("--csv", help="also write the BOM as CSV to this file")
    bom.add_argument("--force", action="store_true", help="overwrite an existing --csv file")
    bom.add_argument(
        "--load",
        default="constant",
        choices=["constant", "paper"],
        help="rail check under the problem's load or the paper's circular motion",
    )
    bom.set_defaults(run=_answering_cannot_hold(cmd_bom))

    net = subparsers.add_parser("netlist", help="write an ngspice netlist of the circuit")
    _add_scaling(net)
    net.add_argument(
        "--form",
        default="behavioural",
        choices=["behavioural", "opamp", "kicad"],
        help="behavioural (equation (4) in volts), opamp (the real parts' models), kicad (a PCB netlist)",
    )
    net.add_argument("--out", help="netlist file to write (.cir; .net for kicad); optional with --run")
    net.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    net.add_argument(
        "--load",
        default="constant",
        choices=["constant", "paper"],
        help="the problem's constant f_ext, or the paper's circular motion",
    )
    net.add_argument(
        "--t-end",
        type=_number,
        help="transient length in s (default 600 RC; with --run 1.5 times the Python model's settling time; paper load: one circle)",
    )
    net.add_argument(
        "--opamp-gain",
        type=_number,
        default=1e7,
        help="op-amp DC gain (opamp form, default 1e7: the OPA4192's typical)",
    )
    net.add_argument("--rounded", action="store_true", help="E-series resistor values (opamp form)")
    net.add_argument(
        "--run",
        action="store_true",
        dest="run_ngspice",  # args.run is the command
        help="run it in ngspice and print the final forces",
    )
    net.set_defaults(run=_answering_cannot_hold(cmd_netlist))

    mc = subparsers.add_parser("tolerance", help="Monte Carlo over component tolerances")
    _add_scaling(mc)
    mc.add_argument("--samples", type=int, default=1000, help="number of circuits (default 1000)")
    mc.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    mc.add_argument(
        "--min-settled",
        type=_share,
        default=MIN_SETTLED,
        help="exit 0 when at least this share of the circuits settles (default %(default)g: a yield, "
        "as for holding; 1 for every circuit)",
    )
    mc.add_argument("--resistor-tolerance", type=_number, default=0.01, help="relative, uniform (default 0.01)")
    mc.add_argument("--capacitor-tolerance", type=_number, default=0.05, help="relative, uniform (default 0.05)")
    mc.add_argument(
        "--opamp-gain-min",
        type=_number,
        default=OPA4192.gain_min,
        help="op-amp DC gain, log-uniform from (default %(default)g) ...",
    )
    mc.add_argument(
        "--opamp-gain-max", type=_number, default=OPA4192.gain_typ, help="... to (default %(default)g, OPA4192)"
    )
    mc.add_argument(
        "--opamp-offset",
        type=_number,
        default=OPA4192.offset_max,
        help="input offset, uniform +-V (default %(default)g)",
    )
    mc.add_argument(
        "--multiplier-gain",
        type=_number,
        default=AD633.gain_error_max,
        help="relative, uniform (default %(default)g, AD633J)",
    )
    mc.add_argument(
        "--multiplier-offset",
        type=_number,
        default=AD633.offset_trimmed,
        help="output offset, uniform +-V (default %(default)g: an AD633 after its trim, what the cone design allows for)",
    )
    mc.add_argument(
        "--diode-leakage",
        type=_number,
        default=DIODE_REVERSE_CURRENT,
        help="the y clamps' diodes' reverse current, A (default %(default)g, the SPICE model's)",
    )
    mc.add_argument("--png", help="write the histograms to this PNG file")
    mc.add_argument("--force", action="store_true", help="overwrite an existing --png file")
    mc.add_argument(
        "--sensitivity",
        type=int,
        default=0,
        metavar="N",
        help="also rank the components, N circuits per component group",
    )
    mc.add_argument("--json", action="store_true", help="print one JSON object")
    mc.add_argument("--quiet", action="store_true", help="no progress on stderr")
    mc.set_defaults(run=_answering_cannot_hold(cmd_tolerance))
