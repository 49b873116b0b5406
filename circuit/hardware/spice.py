"""ngspice netlists of the Fig. 1 circuit, generated as text, and running them.

Two forms, both in the volts of ``circuit.hardware.components`` (X = a x, Y = b y, Z = a z):

- ``behavioural``: each integrator is a capacitor C to ground charged by a B current source
  I = (1/R0) * (sum of c * V(node)) (so dV/dt = lam * (...) exactly, lam = 1/(R0 C)); the
  processors g and grad_g y and the y stage min(-b g, Y) are B voltage sources. This is
  equation (4) in volts, and settles to the float model's optimum.
- ``opamp``: inverting op-amp integrators (C from the inverting input to the output), unity
  inverters for the signals used with a positive weight and the y clamps (an op-amp follower of
  gn with a diode, ``components`` module docstring), with the resistors of ``components.design``,
  the op-amp macromodel of ``_part_models`` and real diodes. The processors' summing stages stay
  B sources (the paraboloid's multipliers are AD633 models).

Both start from zero (``uic``: every capacitor at 0 V), take the load as a source (constant, or
a function of ``time`` such as the paper's circular motion) and write the state nodes at every
time point with ``wrdata``. Node names: x<j>, y<k>, z<r> the states; xn<j>, zn<r> the inverted
states; gn<k> = -b g_k; p<j> = a (grad_g y)_j; v<k> the clamp node min(gn, k Y) and oc<k> its
op-amp's output; q<j>, f<r> the sources a q and a f_ext.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import tempfile
import time as clock
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from circuit.friction import Cone, Paraboloid, Pyramid
from circuit.hardware.components import Design, Parts, far_end, integrator_inputs, nominal_parts, state_nodes
from circuit.hardware.parts import AD633, CLAMP_CAPACITANCE, DIODE_MODEL, OPA4192, SUPPLY_VOLTS, OpAmp
from circuit.problem import PAPER_ANGULAR_RATE, PAPER_CENTRIPETAL_FORCE, PAPER_GRAVITY, PAPER_MASS, ProblemError

FORMS = ("behavioural", "opamp")
DEFAULT_SETTLE = 600.0  # time constants: the paper's example is within 1e-9 of its optimum by then
# Tolerances tight enough that the settled node voltages carry ~1e-9 relative error.
# The real-part form has nanosecond modes (the op-amps' poles): Gear with ordinary tolerances.
# abstol 10 pA: reltol of the signal currents (1 V / R0 is 20 uA); a tighter abstol made the small
# currents of the diodes' charges set ngspice's steps.
PART_OPTIONS = ".options reltol=1e-6 abstol=1e-11 vntol=1e-9 method=gear itl4=100"
TIGHT_OPTIONS = ".options reltol=1e-9 abstol=1e-15 vntol=1e-12 chgtol=1e-20 method=gear maxord=2 itl4=100"


FIRST_STEP = 1e-5  # time constants, ngspice's first (backward Euler) step
# The op-amp model's output holding diodes: sharp (N = 0.1), so a saturated output is within
# 35 mV of its swing from 1 nA to the tail current; ngspice's thermal voltage at its default 27 C.
SAT_IS, SAT_N = 1e-15, 0.1
THERMAL_VOLTAGE = 0.025864


class SpiceError(RuntimeError):
    """ngspice could not run the netlist; the message quotes the log line that says why."""


def _num(value) -> str:
    return f"{float(value):.17g}"


def _processor_lines(d: Design, flaws: ProcessorFlaws, real_multipliers: bool = True) -> list[str]:
    """gn<k> = -b g_k(x) and p<j> = a (grad_g(x) y)_j, in volts. The paraboloid's products come
    from AD633 models (X Y / 10 V, 1 MHz, +-11 V output); the stages that scale and add them
    (op-amp summers) are B sources, with the processor's gain error and output offset."""
    p = d.problem
    a, b = d.volts_per_newton, d.volts_per_multiplier
    model = p.friction
    bound = p.constraints
    lines = []

    def g_line(k: int, expression: str) -> str:
        return f"Bgn{k + 1} gn{k + 1} 0 V=-{_num(1 + flaws.g_gain[k])}*({expression})+{_num(flaws.g_offset[k])}"

    def p_line(j: int, expression: str) -> str:
        return f"Bp{j + 1} p{j + 1} 0 V={_num(1 + flaws.grad_gain[j])}*({expression})+{_num(flaws.grad_offset[j])}"

    if isinstance(model, Paraboloid):
        vm = d.scaling.multiplier_scale
        for i in range(p.m):
            x1, x2, x3, y = f"x{3 * i + 1}", f"x{3 * i + 2}", f"x{3 * i + 3}", f"y{i + 1}"
            for name, left, right in (("sqa", x1, x1), ("sqb", x2, x2), ("pra", x1, y), ("prb", x2, y)):
                if real_multipliers:
                    lines.append(f"Xm{name}{i + 1} {left} 0 {right} 0 m{name}{i + 1} ad633")
                else:  # the exact product, for the behavioural form
                    lines.append(f"Bm{name}{i + 1} m{name}{i + 1} 0 V=V({left})*V({right})/{_num(vm)}")
            mu = p.mu[i]
            lines.append(g_line(i, f"{_num(b * vm / a**2)}*(V(msqa{i + 1})+V(msqb{i + 1}))-{_num(mu * b / a)}*V({x3})"))
            lines.append(p_line(3 * i, f"{_num(2 * vm / b)}*V(mpra{i + 1})"))
            lines.append(p_line(3 * i + 1, f"{_num(2 * vm / b)}*V(mprb{i + 1})"))
            lines.append(p_line(3 * i + 2, f"-{_num(mu * a / b)}*V({y})"))
    elif isinstance(model, Cone):
        for i in range(p.m):
            x1, x2, x3, y = f"V(x{3 * i + 1})", f"V(x{3 * i + 2})", f"V(x{3 * i + 3})", f"V(y{i + 1})"
            mu, eps = p.mu[i], a * bound.eps
            radius = f"sqrt({x1}*{x1}+{x2}*{x2}+{_num(eps**2)})"
            lines.append(g_line(i, f"{_num(b / a)}*({radius}+{_num(eps)}-{_num(mu)}*{x3})"))
            lines.append(p_line(3 * i, f"{_num(a / b)}*{x1}*{y}/{radius}"))
            lines.append(p_line(3 * i + 1, f"{_num(a / b)}*{x2}*{y}/{radius}"))
            lines.append(p_line(3 * i + 2, f"-{_num(mu * a / b)}*{y}"))
    elif isinstance(model, Pyramid):
        normals = bound.grad(np.zeros((p.m, 3)))  # (m, K, 3): g is linear, its gradient constant
        k = p.friction.per_contact
        for i in range(p.m):
            for j in range(k):
                terms = "+".join(f"({_num(b / a * normals[i, j, c])})*V(x{3 * i + c + 1})" for c in range(3))
                lines.append(g_line(i * k + j, terms))
            for c in range(3):
                terms = "+".join(f"({_num(a / b * normals[i, j, c])})*V(y{i * k + j + 1})" for j in range(k))
                lines.append(p_line(3 * i + c, terms))
    else:
        raise ProblemError(f"friction: no netlist for the model {model.name!r}")
    return lines


def _load_lines(d: Design, load) -> list[str]:
    """Sources q<j> = a q_j and f<r> = a f_ext_r: constant, or the paper's moving load."""
    p = d.problem
    a = d.volts_per_newton
    lines = [f"Vq{j + 1} q{j + 1} 0 DC {_num(a * p.q[j])}" for j in range(3 * p.m) if p.q[j] != 0]
    if load == "constant":
        lines += [f"Vf{r + 1} f{r + 1} 0 DC {_num(a * p.wrench[r])}" for r in range(6)]
    elif load == "paper":
        # f_ext = (0, fc sin wt, m g + fc cos wt, 0, 0, 0), through the circuit's load map (the
        # improved network's whitening mixes it into every channel)
        fc, rate = PAPER_CENTRIPETAL_FORCE, PAPER_ANGULAR_RATE
        to_inputs = d.load_map()
        steady, sine, cosine = (
            a * to_inputs[:, 2] * PAPER_MASS * PAPER_GRAVITY,
            a * to_inputs[:, 1] * fc,
            a * to_inputs[:, 2] * fc,
        )
        for r in range(6):
            if sine[r] == 0 and cosine[r] == 0:
                lines.append(f"Vf{r + 1} f{r + 1} 0 DC {_num(steady[r])}")
                continue
            lines.append(
                f"Bf{r + 1} f{r + 1} 0 V={_num(steady[r])}+{_num(sine[r])}*sin({_num(rate)}*time)"
                f"+{_num(cosine[r])}*cos({_num(rate)}*time)"
            )
    else:
        raise ProblemError(f"load: expected 'constant' or 'paper', got {load!r}")
    return lines


@dataclass(frozen=True)
class ProcessorFlaws:
    """Relative gain errors and output offsets (V) of the processors' outputs gn<k> (n_g) and
    p<j> (3m), as ``Parts.multiplier_gain`` / ``multiplier_offset`` hold them (g first)."""

    g_gain: np.ndarray
    g_offset: np.ndarray
    grad_gain: np.ndarray
    grad_offset: np.ndarray

    @classmethod
    def of(cls, d: Design, parts: Parts) -> ProcessorFlaws:
        n_g, n_x = d.problem.n_g, 3 * d.problem.m

        def channels(values) -> np.ndarray:
            return np.broadcast_to(np.asarray(values, dtype=float), (n_g + n_x,))

        gain, offset = channels(parts.multiplier_gain), channels(parts.multiplier_offset)
        return cls(gain[:n_g], offset[:n_g], gain[n_g:], offset[n_g:])


def netlist(
    d: Design,
    form: str = "behavioural",
    t_end: float | None = None,
    load: str = "constant",
    parts: Parts | None = None,
    output: str = "gfonet_out.txt",
    max_step: float = 1.0,
    opamp: OpAmp = OPA4192,
) -> str:
    """The netlist text.

    t_end       transient length (s); default DEFAULT_SETTLE time constants
    load        'constant' (the problem's f_ext) or 'paper' (the paper's circular motion)
    parts       the values of every part of one circuit (default: the exact design values, op-amps
                of typical gain without offset); e.g. one Monte Carlo sample
    output      the file ``wrdata`` writes (time, then the state nodes, one row per time point)
    max_step    the largest step ngspice may take, in time constants 1/lam (every step it takes
                is written)
    opamp       the op-amp whose macromodel the opamp form uses
    """
    if form not in FORMS:
        raise ProblemError(f"--form: expected one of {', '.join(FORMS)}, got {form!r}")
    tau = 1.0 / d.scaling.lam
    t_end = DEFAULT_SETTLE * tau if t_end is None else float(t_end)
    if not (np.isfinite(t_end) and t_end > 0):
        raise ProblemError(f"t_end: must be a finite number of seconds > 0, got {t_end!r}")
    if not (np.isfinite(max_step) and max_step > 0):
        raise ProblemError(f"max_step: must be a finite number of time constants > 0, got {max_step!r}")
    parts = nominal_parts(d, opamp_gain=opamp.gain_typ) if parts is None else parts
    p = d.problem
    nodes = state_nodes(p)
    lines = [
        f"* gfonet: Fig. 1 circuit, {form} form, m = {p.m}, friction {p.friction.name}",
        f"* lam = 1/(R0 C) = {_num(d.scaling.lam)} 1/s, R0 = {_num(d.r0)} ohm, C = {_num(d.capacitor)} F, "
        f"{_num(d.volts_per_newton)} V/N, {_num(d.volts_per_multiplier)} V per unit y",
    ]
    lines += _load_lines(d, load)
    if form == "behavioural":
        lines += _processor_lines(d, ProcessorFlaws.of(d, nominal_parts(d)), real_multipliers=False)
        lines += _behavioural_core(d)
    else:
        values = np.asarray(parts.resistors, dtype=float)
        if values.shape != (len(d.resistors),) or not np.all(np.isfinite(values) & (values > 0)):
            raise ProblemError(f"resistors: expected {len(d.resistors)} finite values > 0 (ohms)")
        gain = np.asarray(parts.opamp_gain, dtype=float)
        if gain.shape not in ((), (d.opamp_count,)) or not np.all(np.isfinite(gain) & (gain > 1)):
            raise ProblemError(f"opamp_gain: must be one finite number > 1 or {d.opamp_count} of them (one per op-amp)")
        lines += _part_models(d, opamp)
        lines += _processor_lines(d, ProcessorFlaws.of(d, parts))
        lines += _opamp_core(d, nodes, parts)
    # ngspice's first step is tstep / 100 and of first order: a small tstep keeps its error small
    lines += [
        ".save " + " ".join(f"v({n})" for n in nodes),  # ngspice keeps only these in memory
        TIGHT_OPTIONS if form == "behavioural" else PART_OPTIONS,
        f".tran {_num(FIRST_STEP * 100 * tau)} {_num(t_end)} 0 {_num(max_step * tau)} uic",
        ".control",
        "set wr_singlescale",
        "set wr_vecnames",
        "set filetype=ascii",
        "run",
        f"wrdata {output} " + " ".join(f"v({n})" for n in nodes),
        "quit",
        ".endc",
        ".end",
    ]
    return "\n".join(lines) + "\n"


def _behavioural_core(d: Design) -> list[str]:
    lines = ["* y stage: v = min(-b g, Y), so that dY/dt = lam max(b g, -Y)"]
    for k in range(d.problem.n_g):
        lines.append(f"Bv{k + 1} v{k + 1} 0 V=min(V(gn{k + 1}),V(y{k + 1}))")
    lines.append("* integrators: C to ground, charged by (1/R0) * (sum of weight * node voltage)")
    conductance = 1.0 / d.r0
    for node, terms in integrator_inputs(d.problem).items():
        total = "+".join(f"({_num(c)})*V({s})" for c, s in terms)
        lines.append(f"C{node} {node} 0 {_num(d.capacitor)} IC=0")
        lines.append(f"Bi{node} 0 {node} I={_num(conductance)}*({total})")
    return lines


def _part_models(d: Design, opamp: OpAmp) -> list[str]:
    """Macromodels written here from the datasheets (circuit.hardware.parts).

    Op-amp: input offset in series with the + input; a differential pair's transconductance,
    I = Imax tanh(gm Vin / Imax), into R1 || C1 sets the DC gain (gm R1), the unity-gain frequency
    (gm / (2 pi C1)) and, through its tail current Imax = slew C1, the slew rate, reached smoothly
    as a real input stage does; the output follows the internal node, which two sharp diodes hold
    within the output swing, as a real output stage saturates (a clamp's op-amp runs open loop
    while its constraint is inactive: unheld, its internal node ran to about A times its input,
    1e7 V, and took 0.5 s at the slew rate to come back). Their hold level is the swing less
    their drop at the tail current, so a fully driven output rests at the swing; smooth, it
    costs ngspice few steps (a hard clip of the output cost a B source and a kink).
    AD633: (X1 - X2)(Y1 - Y2) / 10 V, clipped at its output swing, through its 1 MHz pole."""
    rail = SUPPLY_VOLTS - opamp.swing
    gm = 1e-3
    tail = f"slew*{_num(gm)}/(6.283185307179586*gbw)"  # Imax = slew C1
    hold = f"{_num(rail)}-{SAT_N:g}*{THERMAL_VOLTAGE:g}*ln({tail}/{SAT_IS:g})"
    pole_c = 1.0 / (2 * math.pi * 1e3 * AD633.bandwidth)
    return [
        f"* {opamp.part} ({opamp.maker}) macromodel: vos, aol, gbw, slew per instance; output within {_num(rail)} V",
        f".subckt opamp inp inn out vos=0 aol={_num(opamp.gain_typ)} gbw={_num(opamp.gbw)} slew={_num(opamp.slew)}",
        "Vos ip inp DC {vos}",
        f"Bgm 0 n1 I={{{tail}}}*tanh(V(ip,inn)*{{6.283185307179586*gbw/slew}})",
        f"R1 n1 0 {{aol/{_num(gm)}}}",
        f"C1 n1 0 {{{_num(gm)}/(6.283185307179586*gbw)}}",
        "Eout out 0 n1 0 1",
        f"Vhigh high 0 DC {{{hold}}}",
        f"Vlow low 0 DC {{-({hold})}}",
        "Dhigh n1 high dsat",
        "Dlow low n1 dsat",
        f".model dsat D(Is={SAT_IS:g} N={SAT_N:g})",
        ".ends opamp",
        f"* {AD633.part} ({AD633.maker}): W = (X1 - X2)(Y1 - Y2) / {AD633.scale:g} V, {AD633.bandwidth:g} Hz",
        ".subckt ad633 x1 x2 y1 y2 w",
        f"Bm n1 0 V=max(min((V(x1)-V(x2))*(V(y1)-V(y2))/{_num(AD633.scale)},{_num(AD633.output_swing)}),"
        f"-{_num(AD633.output_swing)})",
        "Rp n1 w 1k",
        f"Cp w 0 {_num(pole_c)}",
        ".ends ad633",
        f".model {DIODE_MODEL}",
    ]


def _opamp_core(d: Design, nodes, parts: Parts) -> list[str]:
    """Integrators, inverters and the y clamps, with the values of ``parts``."""
    values = np.asarray(parts.resistors, dtype=float)
    n_s, n_i, n_g = len(nodes), len(d.inverted), d.problem.n_g

    def each(value, count: int) -> np.ndarray:
        return np.broadcast_to(np.asarray(value, dtype=float), (count,))

    capacitors = each(parts.capacitors, n_s)
    off_int, off_inv, off_clamp = (
        each(parts.offset_integrator, n_s),
        each(parts.offset_inverter, n_i),
        each(parts.offset_clamp, n_g),
    )
    aol = [_num(v) for v in each(parts.opamp_gain, d.opamp_count)]  # integrators, inverters, clamps
    lines = []
    for r, ohms in zip(d.resistors, values):
        virtual = far_end(r)
        if r.role == "in":
            lines.append(f"{r.ref} {r.source} {virtual} {_num(ohms)}")
        else:
            lines.append(f"{r.ref} {virtual} {r.source} {_num(ohms)}")
    for s, node in enumerate(nodes):
        lines.append(f"Xint_{node} 0 n_{node} {node} opamp vos={_num(off_int[s])} aol={aol[s]}")
        lines.append(f"C{node} n_{node} {node} {_num(capacitors[s])} IC=0")
    for i, node in enumerate(d.inverted):
        lines.append(f"Xinv_{node} 0 ni_{node} {node[0]}n{node[1:]} opamp vos={_num(off_inv[i])} aol={aol[n_s + i]}")
    lines.append(
        "* y clamps: v = min(gn, k Y), the follower of gn pulls v down through D when k Y is above gn; CD across D"
    )
    for k in range(n_g):
        lines.append(
            f"Xclamp{k + 1} gn{k + 1} v{k + 1} oc{k + 1} opamp vos={_num(off_clamp[k])} aol={aol[n_s + n_i + k]}"
        )
        lines.append(f"D{k + 1} v{k + 1} oc{k + 1} DBAS116")
        lines.append(f"CD{k + 1} v{k + 1} oc{k + 1} {_num(CLAMP_CAPACITANCE)}")
    return lines


@dataclass
class SpiceResult:
    """A finished ngspice run: times (s), the states in the network's units (state (T, n), u = (x, y, z)),
    the wall-clock time of the run (s) and the log."""

    t: np.ndarray
    states: np.ndarray
    seconds: float
    log: str

    @property
    def final(self) -> np.ndarray:
        return self.states[-1]


_EXPLAINS = re.compile(r"error|singular|too small|abort|fatal|unknown|cannot|not found|failed", re.IGNORECASE)


def _explaining_line(log: str) -> str:
    for line in log.splitlines():
        if _EXPLAINS.search(line):
            return line.strip()
    lines = [line.strip() for line in log.splitlines() if line.strip()]
    return lines[-1] if lines else "(empty log)"


def run(d: Design, text: str, timeout: float = 120.0) -> SpiceResult:
    """Run a netlist made by ``netlist`` (its ``output`` must be the default) in ngspice batch mode."""
    exe = shutil.which("ngspice")
    if exe is None:
        raise SpiceError("ngspice: not found on PATH (Debian/Ubuntu: apt-get install ngspice)")
    with tempfile.TemporaryDirectory(prefix="gfonet-spice-") as name:
        folder = Path(name)
        (folder / "circuit.cir").write_text(text)
        start = clock.perf_counter()
        try:
            done = subprocess.run(
                [exe, "-b", "-o", "log.txt", "circuit.cir"], cwd=folder, capture_output=True, text=True, timeout=timeout
            )
        except subprocess.TimeoutExpired:
            raise SpiceError(
                f"ngspice: no result after {timeout:g} s (the transient is too long or too stiff)"
            ) from None
        seconds = clock.perf_counter() - start
        log_file = folder / "log.txt"
        log = (log_file.read_text(errors="replace") if log_file.exists() else "") + done.stdout + done.stderr
        data_file = folder / _output_name(text)
        if done.returncode != 0 or not data_file.exists():
            raise SpiceError(f"ngspice failed (exit {done.returncode}): {_explaining_line(log)}")
        data = np.loadtxt(data_file, skiprows=1, ndmin=2)
    nodes = state_nodes(d.problem)
    if data.shape[1] != len(nodes) + 1:
        raise SpiceError(f"ngspice: expected {len(nodes) + 1} columns in its output, got {data.shape[1]}")
    return SpiceResult(data[:, 0], data[:, 1:] / d.state_scale(), seconds, log)


def _output_name(text: str) -> str:
    match = re.search(r"^wrdata (\S+)", text, re.MULTILINE)
    if not match:
        raise SpiceError("netlist: no wrdata line, so ngspice would write no results")
    return match.group(1)


def simulate_spice(d: Design, form: str = "behavioural", **options) -> SpiceResult:
    """Generate the netlist and run it (options as for ``netlist``)."""
    return run(d, netlist(d, form, **options))


SETTLE_SHARE = 1e-3  # settled: within this share of the final value
SETTLED_BEFORE = 0.8  # ... from this share of the run on (a run still moving in its last 20 % has not settled)
# A nominal circuit at rest farther than this from the optimum has not computed it: the real parts'
# own error on the builds measured is below 1e-3 (diode leakage, finite gain; docs/hardware.md).
REACHED = 1e-2


@dataclass(frozen=True)
class OptimumComparison:
    """An ngspice run against the optimum of the circuit's problem (from the reference solver,
    a check only): relative force error, the settling time (s) to SETTLE_SHARE of the final
    forces, the run's length (s), and ``remaining``, the estimated relative distance the forces,
    or the equilibrium multipliers z, still have to go after the run (``remaining_motion``, the
    larger of the two). It settled when it was within
    SETTLE_SHARE of its final forces before SETTLED_BEFORE of the run and less than SETTLE_SHARE
    remains: a slow mode moves little in the last part of a run but has far to go."""

    force_error: float
    settle_seconds: float
    run_seconds: float
    remaining: float = 0.0

    @property
    def settled(self) -> bool:
        return self.settle_seconds <= SETTLED_BEFORE * self.run_seconds and self.remaining <= SETTLE_SHARE

    @property
    def solved(self) -> bool:
        """Settled, and at the optimum within REACHED."""
        return self.settled and self.force_error <= REACHED

    def text(self) -> str:
        if self.settle_seconds > SETTLED_BEFORE * self.run_seconds:
            return (
                f"not settled: the forces still move by more than {SETTLE_SHARE:g} of their final value in the last "
                f"{1 - SETTLED_BEFORE:.0%} of the {self.run_seconds * 1e6:.0f} us run (force error against the optimum "
                f"at its end {self.force_error:.3e})"
            )
        if not self.settled:
            return (
                f"not settled: a slow mode is still moving the forces; extrapolated from the last {3 * WINDOW:.0%} of "
                f"the {self.run_seconds * 1e6:.0f} us run they have {self.remaining:.3g} of their size left to go "
                f"(force error against the optimum at its end {self.force_error:.3e})"
            )
        measured = (
            f"force error against the optimum |x - x*|/|x*| = {self.force_error:.3e}; settling time to "
            f"{SETTLE_SHARE:g} of the final forces: {self.settle_seconds * 1e6:.1f} us"
        )
        if self.force_error > REACHED:
            return (
                f"not at the optimum: {measured}, but the error is more than {REACHED:g}, which the real parts do "
                f"not explain: a mode slower than the run moves the forces too little to see, or the circuit "
                f"rests at another equilibrium"
            )
        return measured


WINDOW = 0.1  # share of the run in each of the three last windows ``remaining_motion`` compares
REST = SETTLE_SHARE / 100  # a move this small over a window is rest, whatever its trend


def remaining_motion(t: np.ndarray, x: np.ndarray) -> float:
    """How far the forces x (time points, 3m) still have to go after the run, relative to their
    size, from the run alone (no optimum): the moves d1 and d2 of the forces' mean over the last
    WINDOW of the run and over the two WINDOWs before it. A decaying mode moves the means by a
    geometric series, so r = d1 / d2 < 1 leaves the last mean d1 r / (1 - r) to go (the end of
    the run is nearer); a move that does not shrink (r >= 1) has an unknown way to go (inf).
    Moves below REST of the forces are rest (ngspice's own tolerance is 1e-6 relative). Means,
    not the forces at three instants: a ripple many times faster than a window moves them
    little, where sampled at instants it looked like motion that does not shrink (the y clamps of
    a contact whose optimal force is zero keep a limit cycle: at its apex every facet's clamp sits
    at its diode's turn-on, which its op-amp crosses at 2 pi GBW times its 1e-5 V input)."""
    size = float(np.linalg.norm(x[-1]))
    edges = [t[-1] * (1 - k * WINDOW) for k in (3, 2, 1, 0)]
    means = [_window_mean(t, x, start, stop) for start, stop in zip(edges, edges[1:])]
    d2, d1 = float(np.linalg.norm(means[1] - means[0])), float(np.linalg.norm(means[2] - means[1]))
    if d1 <= REST * size:
        return 0.0
    ratio = d1 / d2 if d2 > 0 else math.inf
    return d1 * ratio / (1 - ratio) / size if ratio < 1 else math.inf


def _window_mean(t: np.ndarray, x: np.ndarray, start: float, stop: float) -> np.ndarray:
    """The time average of x over [start, stop] (trapezoids: ngspice's steps are uneven)."""
    inside = (t > start) & (t < stop)
    times = np.concatenate([[start], t[inside], [stop]])
    ends = np.array([[np.interp(edge, t, column) for column in x.T] for edge in (start, stop)])
    values = np.concatenate([ends[:1], x[inside], ends[1:]])
    return np.trapezoid(values, times, axis=0) / (stop - start)


def against_optimum(d: Design, result: SpiceResult) -> OptimumComparison:
    """The run's forces in newtons (``Design.forces``) against the optimum's."""
    n_x = 3 * d.problem.m
    x_star = d.optimum_forces()  # design() checked it exists
    x = d.forces(result.states[:, :n_x])
    final = x[-1]
    away = np.linalg.norm(x - final, axis=1) > SETTLE_SHARE * np.linalg.norm(final)
    last_away = int(np.nonzero(away)[0].max()) + 1 if away.any() else 0
    settle = float(result.t[min(last_away, len(result.t) - 1)])
    z = result.states[:, -6:]  # z integrates the equilibrium error: while it moves, the forces will
    return OptimumComparison(
        float(np.linalg.norm(final - x_star) / np.linalg.norm(x_star)),
        settle,
        float(result.t[-1]),
        max(remaining_motion(result.t, x), remaining_motion(result.t, z)),
    )
