"""Monte Carlo over component tolerances, vectorised over thousands of circuits.

Each sample is one op-amp circuit of ``circuit.hardware.components.design`` built from parts drawn at
random (``Tolerances``), turned into non-ideal Fig. 1 blocks by ``components.opamp_nonideal``
(with the op-amps' rails, so a node that would leave them saturates) and packed into ONE batch
(``built_circuit.BatchedCircuit``: per-circuit weights, gains, leaks and offsets). The batch is
integrated from zero (every capacitor discharged) in the dimensionless time tau = lam t by the
Bogacki-Shampine 3(2) pair (compiled, ``compiled_circuit.advance``: between two checks each
circuit takes all its steps at once, the circuits spread over the cores), each circuit with its
own error-controlled steps (error within RTOL of the force scale + |u| per step): a fixed step,
stable at the optimum, was measured to run circuits to the rails where their transients are
faster (the smoothed cone's vertex, the pyramid's facet switches). Each circuit's step is capped
at the stability limit of the ideal network at the optimum (``_step_size``), or of its own
linearisation where near rest its steps are rejected or cycle past that (``_Batch.recap``): at
the cap the step map has the circuit's equilibria as its fixed points and comes to rest there,
without the cap it would jitter at the error tolerance. A stiff network, whose cap would make
the explicit steps cost more than implicit ones, takes the modified Rosenbrock 2(3) pair's
steps instead (Shampine and Reichelt's, as MATLAB's ode23s: L-stable, so at any step length its
fixed points are the circuit's equilibria, and no cap is needed). So what is measured is what
the circuit does: it settles or it does not. Every
CHECK_EVERY (5) time constants each circuit is checked, all at the same time (each one's last
step lands on it); it has settled at the first check where

- its rate |du/dtau| / force_scale is at most ``tol`` (SETTLED_RATE), or
- from a judging time on (MONTE_CARLO_JUDGE_AFTER in the Monte Carlo, JUDGE_AFTER there too for
  a circuit whose holding under Coulomb friction is undecided, UNDECIDED_MARGIN, and for one
  circuit's prediction), its remaining motion is small: the path its forces x (newtons,
  ``Design.forces``) travelled, followed at every accepted step, over the last WINDOW of the
  elapsed time (d1) and the WINDOW before (d2) is a geometric decay r = d1 / d2 < 1 that leaves
  d1 r / (1 - r) <= SETTLE_SHARE of the forces' size to go (``spice.remaining_motion``'s rule and
  constants, on the path instead of the displacement, so that no oscillation between two checks
  looks like rest); d1 itself is at most SETTLE_SHARE of that size; and the rates now of x and
  of z, over one more window, are each at most SETTLE_SHARE of their size (z integrates the
  equilibrium error: while it moves, the forces will). Moves that do not shrink (r >= 1) are
  never settled.

The windows are shares of the elapsed time (as for ``netlist --run``), so they grow with the run
and outlast every mode faster than the one being extrapolated. A settled circuit is no longer
integrated (the batch shrinks): its state at that check is kept, with no extrapolation to its
limit, so one settled by its remaining motion is, by that estimate, within SETTLE_SHARE of its
limit (force errors resolved to about 1e-3 relative, far below the 1e-2 .. 1e-1 the tolerances
cause), one settled by its rate to about its rate times its slowest time constant. Its settling
time (time constants RC) is that check's time: for the remaining motion an upper bound of when
it came within SETTLE_SHARE of its limit, never below the judging time. A circuit that meets neither
test by ``max_time`` has not settled.

Measures, each against the ideal problem (the true G, the true load):

    force error           |x - x*| / |x*|, x* the reference optimum
    equilibrium residual  |G x + f_ext| / force_scale (how far the object is from balance)
    slip margin           1 - max_i |t_i| / (mu_i n_i) over the loaded contacts (force above
                          IDLE_SHARE * force_scale): Coulomb holds where it is >= 0; -inf when a
                          loaded contact pulls (negative normal force), which no fingertip can

Distributions of the draws: resistors and capacitors uniform within +-tolerance, op-amp DC gain
log-uniform in [gain_min, gain_max] (each op-amp its own), offsets uniform within +-offset; the
clamp diodes' reverse current is one figure for all (it varies more with temperature than between
parts).
"""

from __future__ import annotations

import math
import time as clock
from dataclasses import asdict, dataclass, replace

import numpy as np

from circuit.hardware import compiled_circuit
from circuit.hardware.built_circuit import built
from circuit.hardware.components import IDLE_SHARE, Design, Parts, length_unit, network_line, nominal_parts
from circuit.hardware.parts import AD633, DIODE_REVERSE_CURRENT, OPA4192
from circuit.hardware.spice import SETTLE_SHARE, WINDOW
from circuit.network import network_rhs
from circuit.problem import ProblemError

TARGET_SECONDS = 60.0  # the budget: 10,000 circuits of the paper example in under this
SETTLED_RATE = 1e-9  # a circuit has settled when |du/dtau| is below this times the force scale
# time constants, the float model's own longest run: an ideal network's slowest settle in about
# 3000 (the m = 8 pyramid:20 of the benchmark), but the parts make some circuits much slower
# (pyramid:20 real grasp #42: the ideal network in about 220 RC, 5 % of its circuits after 4000 and
# up to 17,500 RC), as are networks of nearly unholdable grasps (#0: the ideal one in 14,000 RC).
# Settled circuits leave the batch, so only the slow ones pay for the length.
DEFAULT_MAX_TIME = 2e4
MAX_STEP = 2.0  # time constants, the longest step cap tried (``_step_size``)
MIN_STEP = 2e-3  # ... and the shortest
# Rosenbrock's steps instead of Bogacki-Shampine's (``_step_size``) where they cost less: a
# Bogacki-Shampine step costs 3 right-hand sides and is at most the cap long, a Rosenbrock step
# n + 3 (n for its Jacobian, by differences) and about ROSENBROCK_STEP long (time constants; measured
# on the cone's real grasps #2, #31, #37, #40, #41, m = 5 - 8: the same statistics either way to 6
# digits, the crossover near a cap of 0.015 RC at n = 34)
ROSENBROCK_STEP = 0.2
ROSENBROCK, BOGACKI_SHAMPINE = "modified Rosenbrock 2(3)", "Bogacki-Shampine 3(2)"  # the pairs, as reported
RTOL = 1e-6  # the error a step may make, relative to the force scale + |u| (rms over the state)
STEP_CHANGE = (0.2, 5.0)  # the least and most a circuit's step may change by from one step to the next
CHECK_EVERY = 5.0  # time constants between the checks of every circuit
# progress reports at 100, 200, 500, 1000, ... time constants (multiples of CHECK_EVERY)
PROGRESS_AT = [k * 10.0**e for e in range(2, 7) for k in (1, 2, 5)]
NEAR_REST = 1e-3  # a circuit whose rate is below this times the force scale is near rest (``_Batch.recap``)
DIVERGED = 1e3  # a state this many times the optimum's largest value has run away
STEP_SAFETY = 1.5  # the step cap must stay stable for modes this much faster than the ideal circuit's
# time constants before the remaining motion is judged, for one circuit (``netlist --run``'s run
# length, the dropped weights' effect): 94 % of the paper grasp's toleranced circuits (10,000, the
# commands' 10 % margin; all of 500 without it) meet the rate test before this and keep its finer
# resolution; the windows (0.1 of the elapsed time, >= 100 RC) then outlast every mode but the slowest
JUDGE_AFTER = 1000.0
# ... and in the Monte Carlo, where a resolution of about 1e-2 serves force errors of 1e-2 .. 1e-1:
# the windows then last 30 RC or more, twice the slowest mode of the ideal networks of the
# benchmark's grasps (15 - 32 RC). Measured against judging from 1000 RC: the same force-error
# percentiles to 1.5e-3 on the paper's grasp and on 20 pyramid:20 and 10 paraboloid real grasps
# (200 circuits each), in a third of the time; on 20 circuits of the m = 8 pyramid:20 grasp the
# forces lay a median 1.9e-3, at most 8.8e-3 from where they are at 8000 RC (1.0e-3 and 6.4e-3
# judged from 1000 RC: the multipliers' drift, ``_slowing``)
MONTE_CARLO_JUDGE_AFTER = 300.0
# ... except a circuit whose Coulomb slip margin is within this of 0 when it would be judged: the
# motion its forces have left at 300 RC can turn that verdict (measured: the paper's pyramid:20
# build without a friction margin held on 98.0 % of 500 circuits judged from 300 RC, 99.8 % from
# 1000, their slip margins moving by up to 1.5e-3), so it waits for JUDGE_AFTER or the rate test
UNDECIDED_MARGIN = 1e-2


@dataclass(frozen=True)
class Tolerances:
    """Part tolerances (see the module docstring for the distributions).

    resistor, capacitor      relative (0.01 = 1 %)
    opamp_gain_min/max       DC open-loop gain range (inf, inf: ideal op-amps)
    opamp_offset             input offset voltage, V
    multiplier_gain          relative gain error of the processors' multipliers
    multiplier_offset        output offset of the processors, V
    diode_leakage            reverse current of every y clamp's diode, A (not drawn: one figure)
    """

    resistor: float = 0.01
    capacitor: float = 0.05
    opamp_gain_min: float = OPA4192.gain_min
    opamp_gain_max: float = OPA4192.gain_typ
    opamp_offset: float = OPA4192.offset_max
    multiplier_gain: float = AD633.gain_error_max
    multiplier_offset: float = AD633.offset_trimmed  # its 50 mV maximum is trimmed out
    diode_leakage: float = DIODE_REVERSE_CURRENT  # every clamp diode's, as in the SPICE model

    def checked(self) -> Tolerances:
        for name in ("resistor", "capacitor", "opamp_offset", "multiplier_gain", "multiplier_offset", "diode_leakage"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ProblemError(f"{name}: a tolerance must be a finite number >= 0, got {value!r}")
        for name in ("resistor", "capacitor", "multiplier_gain"):
            if getattr(self, name) >= 1:
                raise ProblemError(f"{name}: a relative tolerance must be below 1 (100 %), got {getattr(self, name)!r}")
        low, high = self.opamp_gain_min, self.opamp_gain_max
        if not (low > 1 and high >= low) or math.isnan(low) or math.isnan(high):
            raise ProblemError(
                f"opamp_gain_min: the op-amp gain range must satisfy 1 < min <= max, got {low!r}..{high!r}"
            )
        return self


IDEAL_PARTS = Tolerances(0.0, 0.0, math.inf, math.inf, 0.0, 0.0, 0.0, 0.0)


RESISTOR_GROUPS = ("weights Q, G, G'", "load f_ext, q", "processor inputs", "inverters", "y clamps")


def resistor_group(r) -> str:
    """Which of RESISTOR_GROUPS a designed resistor belongs to."""
    if r.amp.kind == "inv":
        return "inverters"
    if r.amp.kind == "clamp" or r.signal[0] == "v":  # Rs, and int_y's input from the clamp node
        return "y clamps"
    if r.signal[0] in "xz":
        return "weights Q, G, G'"
    if r.signal[0] in "fq":
        return "load f_ext, q"
    return "processor inputs"


def sample_parts(
    d: Design, tol: Tolerances, count: int, rng: np.random.Generator, resistors_in: str | None = None
) -> Parts:
    """``count`` circuits' worth of parts around the exact design values; ``resistors_in`` limits
    the resistor tolerance to one of RESISTOR_GROUPS (the others exact)."""
    p = d.problem
    n_r = len(d.resistors)

    def spread(width, shape):
        return rng.uniform(-width, width, size=shape) if width > 0 else np.zeros(shape)

    resistor_spread = spread(tol.resistor, (count, n_r))
    if resistors_in is not None:
        if resistors_in not in RESISTOR_GROUPS:
            raise ProblemError(f"resistors_in: expected one of {', '.join(RESISTOR_GROUPS)}, got {resistors_in!r}")
        resistor_spread *= np.array([resistor_group(r) == resistors_in for r in d.resistors])
    resistors = d.resistor_values(rounded=False) * (1.0 + resistor_spread)
    capacitors = d.capacitor * (1.0 + spread(tol.capacitor, (count, p.state_size)))
    if math.isinf(tol.opamp_gain_min):
        gain = np.full((count, d.opamp_count), np.inf)
    else:  # every op-amp its own gain
        low, high = math.log(tol.opamp_gain_min), math.log(tol.opamp_gain_max)
        gain = np.exp(rng.uniform(low, high, size=(count, d.opamp_count)))
    n_mult = p.n_g + 3 * p.m
    # Without multipliers (the pyramid) a processor is a resistor network around an op-amp: its gain
    # spreads like its resistors, its offset is the op-amp's times a noise gain of about 2.
    has_multipliers = d.multipliers_per_contact > 0
    processor_gain = tol.multiplier_gain if has_multipliers else tol.resistor
    processor_offset = tol.multiplier_offset if has_multipliers else 2 * tol.opamp_offset
    return Parts(
        resistors,
        capacitors,
        gain,
        spread(tol.opamp_offset, (count, p.state_size)),
        spread(tol.opamp_offset, (count, len(d.inverted))),
        spread(tol.opamp_offset, (count, p.n_g)),
        spread(processor_gain, (count, n_mult)),
        spread(processor_offset, (count, n_mult)),
        tol.diode_leakage,
    )


def _step_size(problem, state) -> tuple[float, bool]:
    """The longest step (tau units) any circuit takes, and whether its steps are Rosenbrock's. The
    Bogacki-Shampine pair's is the longest that keeps every mode of the ideal network's
    linearisation at ``state`` (a finite-difference Jacobian of ``network_rhs``, without the modes
    near zero of degenerate constraints) stable for its map (stability polynomial 1 + z + z^2/2 +
    z^3/6) with eigenvalues inflated by STEP_SAFETY (room for the parts' spread). Near its
    equilibrium a circuit's error estimate lets the step grow to this cap and no further: below
    the stability edge the step map is a contraction whose fixed points are exactly the
    circuit's equilibria, so the state comes to rest (at the edge it would jitter at the error
    tolerance for ever). A network whose cap is so short that the modified Rosenbrock pair's
    steps cost less (ROSENBROCK_STEP) takes those instead, up to MAX_STEP: L-stable, it comes to
    rest at the circuit's equilibria at any step length."""
    n = problem.state_size
    h = 1e-7 * max(1.0, float(np.abs(state).max()))
    base = network_rhs(problem, state)
    jac = np.empty((n, n))
    for i in range(n):
        shifted = state.copy()
        shifted[i] += h
        jac[:, i] = (network_rhs(problem, shifted) - base) / h
    modes = np.linalg.eigvals(jac)
    step = float(_stable_steps(modes[np.abs(modes) > 1e-9][None] * STEP_SAFETY)[0])
    if _rosenbrock_pays(step, n):
        return MAX_STEP, True
    return step, False


def _rosenbrock_pays(cap, n: int):
    """Whether Rosenbrock's steps cost less than Bogacki-Shampine's of at most ``cap`` (time
    constants) for n states: 3 / cap right-hand sides per RC against (n + 3) / ROSENBROCK_STEP."""
    return cap * (n + 3) < 3 * ROSENBROCK_STEP


# the step caps tried, longest first: a fine grid of long steps, then a coarse one down to MIN_STEP
CAP_STEPS = np.concatenate([np.linspace(MAX_STEP, MAX_STEP / 40, 80), np.geomspace(MAX_STEP / 44, MIN_STEP, 40)])


def _stable_steps(modes: np.ndarray) -> np.ndarray:
    """For each row of ``modes`` (eigenvalues per time constant; zeros fill), the longest of
    CAP_STEPS at which the Bogacki-Shampine map (stability polynomial 1 + z + z^2/2 + z^3/6)
    damps every one; 0 for a row that no step of CAP_STEPS damps."""
    steps = np.zeros(len(modes))
    todo = np.arange(len(modes))
    for step in CAP_STEPS:
        z = step * modes[todo]
        stable = np.all(np.abs(1 + z + z**2 / 2 + z**3 / 6) <= 1.0, axis=1)
        steps[todo[stable]] = step
        todo = todo[~stable]
        if todo.size == 0:
            break
    return steps


def _own_caps(circuit, rows: np.ndarray, v: np.ndarray, longest: float) -> np.ndarray:
    """The own step caps of the circuits ``rows`` of the batch at their states v: as
    ``_step_size``, on the linearisation of the circuit as built (a finite-difference Jacobian of
    its rates), its decaying modes inflated by STEP_SAFETY; at most ``longest``, at least MIN_STEP."""
    count, n = v.shape
    h = 1e-7 * np.maximum(1.0, np.abs(v).max(axis=1))[:, None]
    base = circuit.rates(rows, v)
    jac = np.empty((count, n, n))
    for i in range(n):
        shifted = v.copy()
        shifted[:, i] += h[:, 0]
        jac[:, :, i] = (circuit.rates(rows, shifted) - base) / h
    modes = np.linalg.eigvals(jac) * STEP_SAFETY
    modes = np.where(modes.real < 0, modes, 0.0)  # a growing mode is the circuit's own: accuracy, not stability
    return np.clip(_stable_steps(modes), MIN_STEP, longest)


@dataclass
class MonteCarloResult:
    """Per-circuit measures (arrays of length ``samples``) and how the run went."""

    samples: int
    force_error: np.ndarray
    equilibrium_residual: np.ndarray
    slip_margin: np.ndarray
    settled: np.ndarray
    settle_time: np.ndarray  # time constants; nan where not settled
    still_moving: np.ndarray  # settled by their forces' remaining motion, some multiplier still moving
    diverged: np.ndarray  # ran away (unstable)
    saturated: np.ndarray  # some node at a rail at the end
    ideal_slip_margin: float
    seconds: float
    tolerances: Tolerances
    longest_step: float  # time constants: no circuit's step was longer (``_step_size``)
    method: str  # the Runge-Kutta or Rosenbrock pair that took the steps from the start
    rosenbrock: np.ndarray  # which circuits took Rosenbrock's steps (all, or those stiff near rest)
    max_time: float  # time constants: no circuit ran longer

    @property
    def settled_share(self) -> float:
        return float(np.mean(self.settled))

    def _stats(self, values):
        v = values[self.settled]
        if v.size == 0:
            return {"median": None, "p95": None, "p99": None, "max": None}
        return {
            "median": float(np.median(v)),
            "p95": float(np.percentile(v, 95)),
            "p99": float(np.percentile(v, 99)),
            "max": float(v.max()),
        }

    def summary(self) -> dict:
        return {
            "samples": self.samples,
            "settled_share": self.settled_share,
            "still_moving_share": float(np.mean(self.still_moving)),
            "diverged_share": float(np.mean(self.diverged)),
            "saturated_share": float(np.mean(self.saturated)),
            "force_error": self._stats(self.force_error),
            "equilibrium_residual": self._stats(self.equilibrium_residual),
            "slip_margin": {
                **self._stats(self.slip_margin),
                "min": float(self.slip_margin[self.settled].min()) if self.settled.any() else None,
                "ideal": self.ideal_slip_margin,
            },
            "settle_time_rc": self._stats(self.settle_time),
            "holding_share": float(np.mean(self.slip_margin[self.settled] >= 0)) if self.settled.any() else 0.0,
            "pulling_share": float(np.mean(np.isinf(self.slip_margin[self.settled]))) if self.settled.any() else 0.0,
            "seconds": self.seconds,
            "max_time_rc": self.max_time,
            "rosenbrock_share": float(np.mean(self.rosenbrock)),
            "tolerances": asdict(self.tolerances),
        }

    def _switched(self) -> str:
        stiff = int(self.rosenbrock.sum())
        if stiff == 0 or self.method == ROSENBROCK:  # none switched, or all took it from the start
            return ""
        circuits = "1 circuit" if stiff == 1 else f"{stiff} circuits"
        return f"; {circuits} stiff near rest took {ROSENBROCK} steps up to {MAX_STEP:g} RC"

    def text(self) -> str:
        s = self.summary()
        lines = [
            f"Monte Carlo: {self.samples} circuits in {self.seconds:.1f} s "
            f"({self.method}, steps up to {self.longest_step:.3g} RC{self._switched()}, runs up to {self.max_time:.4g} RC); "
            f"{s['settled_share']:.2%} settled, "
            f"{s['diverged_share']:.2%} ran away (unstable), {s['saturated_share']:.2%} end with a node at "
            f"a rail; {s['still_moving_share']:.2%} settled by their forces while some multiplier still moves "
            f"(their forces may still move by about 1e-3; judged from {MONTE_CARLO_JUDGE_AFTER:g} RC on, from "
            f"{JUDGE_AFTER:g} RC where the slip margin is within {UNDECIDED_MARGIN:g} of 0, so no settling time below it)"
        ]
        for key, label in (
            ("force_error", "force error |x - x*|/|x*|"),
            ("equilibrium_residual", "equilibrium |Gx + f|/f_scale"),
            ("slip_margin", "Coulomb slip margin"),
            ("settle_time_rc", "settling time (RC)"),
        ):
            st = s[key]
            if st["median"] is None:
                lines.append(f"  {label:<30} (no circuit settled)")
                continue
            lowest = f"  min {st['min']:.3e}" if "min" in st else ""
            lines.append(
                f"  {label:<30} median {st['median']:.3e}  95% {st['p95']:.3e}  99% {st['p99']:.3e}  "
                f"max {st['max']:.3e}{lowest}"
            )
        lines.append(
            f"  slip margin of the ideal circuit {self.ideal_slip_margin:+.4f}; circuits holding under "
            f"Coulomb (margin >= 0): {s['holding_share']:.2%}; with a loaded contact pulling (normal "
            f"force <= 0, margin -inf): {s['pulling_share']:.2%}"
        )
        return "\n".join(lines)


def _slip_margin(problem, x):
    """1 - the largest Coulomb ratio over the loaded contacts; -inf if a loaded contact pulls.
    A contact whose force is below IDLE_SHARE * force_scale carries nothing that matters (a real
    finger commanded to pull that little just lets go)."""
    return 1.0 - problem.coulomb_ratio(x, unloaded=IDLE_SHARE).max(axis=-1)


def run_batch(
    d: Design,
    parts: Parts,
    tol: float = SETTLED_RATE,
    max_time: float = DEFAULT_MAX_TIME,
    progress=None,
    judge_after: float = JUDGE_AFTER,
):
    """Integrate the batch of circuits built from ``parts`` from zero for at most ``max_time`` time
    constants, judging their remaining motion from ``judge_after`` on. Returns (u (B, n) at the end, settled (B,), settle time (B,)
    in time constants, diverged (B,), the ``Integration`` it used).

    Each circuit takes its own error-controlled steps, none longer than ``_step_size`` (see
    ``_integrate``), so what it does is the circuit's doing, not the integrator's: one whose
    state exceeds DIVERGED times the optimum's largest value has run away (diverged), one held
    at a rail is at a rail (its state stays there, as in the circuit)."""
    how = _integration(d, tol, max_time, judge_after)
    run = _integrate(d, parts, how, progress)
    return run.u, run.settled, run.settle_time, run.ran_away, how


def _integration(
    d: Design, tol: float, max_time: float, judge_after: float, undecided_after: float | None = None
) -> Integration:
    """How ``run_batch`` integrates the design's circuits (its docstring); ``undecided_after``
    defaults to ``judge_after``."""
    optimum = d.optimum_state
    bound = DIVERGED * max(float(np.abs(optimum).max()), d.problem.force_scale)
    undecided = judge_after if undecided_after is None else undecided_after
    return Integration(*_step_size(d.problem, optimum), tol, max_time, bound, judge_after, undecided)


def saturated(d: Design, parts: Parts, u) -> np.ndarray:
    """Which circuits of the batch have some node at a rail in state u (B, n)."""
    return built(d, parts).at_rail(u)


@dataclass(frozen=True)
class Integration:
    """How ``_integrate`` runs: the longest step (time constants) and whether the steps are
    Rosenbrock's (``_step_size``), the settling rate, the longest time (time constants), the
    state bound past which a circuit has run away (see ``run_batch``), the time from which the
    remaining motion is judged and the time from which it is judged on a circuit whose holding
    under Coulomb friction is undecided (UNDECIDED_MARGIN)."""

    longest_step: float
    implicit: bool
    settle_tol: float
    max_time: float
    bound: float
    judge_after: float
    undecided_after: float

    @property
    def method(self) -> str:
        return ROSENBROCK if self.implicit else BOGACKI_SHAMPINE


@dataclass
class BatchRun:
    """What ``_integrate`` found for its circuits: final states, settled, settling time (time
    constants, nan if not settled), which ran away and which took Rosenbrock's steps."""

    u: np.ndarray
    settled: np.ndarray
    settle_time: np.ndarray
    ran_away: np.ndarray
    rosenbrock: np.ndarray


class _Motion:
    """The path the forces of every circuit of an ``_integrate`` run have travelled (newtons,
    ``Design.forces``, summed over every Runge-Kutta step by ``compiled_circuit.advance``, so no
    oscillation hides between two checks), kept at each check, with the test of the module
    docstring on it."""

    def __init__(self, d: Design, count: int) -> None:
        self.d, self.n_x = d, 3 * d.problem.m
        self.path = np.zeros(count)  # travelled so far, for the rows of the batch being integrated
        self.forces = np.zeros((count, self.n_x))  # ... and where they are now (zero at the start)
        self.times = [0.0]
        self.paths = [np.zeros(count)]  # the path of every circuit at each check
        self.units = d.forces(np.ones(self.n_x))  # newtons per unit of each x integrator

    def keep(self, rows: np.ndarray) -> None:
        """Only the batch's rows ``rows`` are integrated from now on."""
        self.path, self.forces = self.path[rows], self.forces[rows]

    def check(self, t: float, active: np.ndarray) -> None:
        """Note the path at check time t (``active``: the circuits the batch's rows are); forget
        the checks no window reaches any more (the windows start at (1 - 2 WINDOW) t, t grows)."""
        path = self.paths[-1].copy()
        path[active] = self.path
        self.times.append(t)
        self.paths.append(path)
        while self.times[1] <= (1 - 2 * WINDOW) * t:
            del self.times[0], self.paths[0]

    def _path_at(self, t: float, active: np.ndarray) -> np.ndarray:
        times = np.asarray(self.times)  # between two checks the path is taken as linear
        j = min(max(int(np.searchsorted(times, t, side="right")) - 1, 0), len(times) - 2)
        w = (t - times[j]) / (times[j + 1] - times[j])
        return (1 - w) * self.paths[j][active] + w * self.paths[j + 1][active]

    def settled(self, active: np.ndarray) -> np.ndarray:
        """Which of the batch's rows have at most SETTLE_SHARE of their forces' size to go and
        moved by at most that in the last window (module docstring)."""
        t = self.times[-1]
        before, middle = (self._path_at(t * (1 - k * WINDOW), active) for k in (2, 1))
        d2, d1 = middle - before, self.path - middle
        share = SETTLE_SHARE * np.linalg.norm(self.forces, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(d2 > 0, d1 / d2, np.inf)
            left = np.where(ratio < 1, d1 * ratio / (1 - ratio), np.inf)
        return (left <= share) & (d1 <= share)


def _judged(d: Design, how: Integration, v: np.ndarray, t: float) -> np.ndarray:
    """Which of the batch's rows (states v) have their remaining motion judged at time t: from
    ``how.judge_after`` on, but from ``how.undecided_after`` on for a circuit whose slip margin is
    now within UNDECIDED_MARGIN of 0."""
    judged = np.full(len(v), t >= how.judge_after)
    if how.judge_after <= t < how.undecided_after:
        margin = _slip_margin(d.grasp, d.forces(v[:, : 3 * d.problem.m]))
        judged &= np.abs(margin) >= UNDECIDED_MARGIN
    return judged


def _slowing(motion: _Motion, active: np.ndarray, v: np.ndarray, rates: np.ndarray, judged: np.ndarray) -> np.ndarray:
    """The remaining-motion test (module docstring) on the batch's rows that are ``judged`` now
    (``_judged``): the forces' path says they are within SETTLE_SHARE of their limit, and the speeds now of the
    forces |dx/dtau| and of the equilibrium multipliers |dz/dtau|, over one more window, are each
    at most SETTLE_SHARE of their size (in the network's units, as for the rate test). z
    integrates the equilibrium error G x + f_ext: while it moves the object is not balanced and
    the forces will follow (measured: circuits of pyramid:20 real grasp #8, whose network's
    slowest mode is about 1e-5 per RC, had forces still to within 1e-3 over 200 RC at 2300 RC
    while z crept, and moved from 0.95 to 0.80 of the optimum's size away by 20,000 RC). The
    friction multipliers y may still move (``MonteCarloResult.still_moving``): on a contact with
    more nearly active constraints than force components (a pyramid's idle contact near its
    vertex) the offsets drift them along directions that leave the forces as they are, for up to
    tens of thousands of RC, until one reaches 0; the forces then move a little (measured: 3e-5 of
    their size on pyramid:20 real grasp #3, 1.5e-3 on one paper pyramid:6 circuit)."""
    if not judged.any():
        return judged
    t = motion.times[-1]
    x, z = slice(0, motion.n_x), slice(v.shape[1] - 6, v.shape[1])

    def still(part: slice) -> np.ndarray:
        return np.linalg.norm(rates[:, part], axis=1) * WINDOW * t <= SETTLE_SHARE * np.linalg.norm(v[:, part], axis=1)

    return still(x) & still(z) & motion.settled(active) & judged


class _Batch:
    """The circuits of an ``_integrate`` run still integrated (``active``: their rows of the
    parts), with each one's state v, its rates there (the first stage of its next step: the
    Bogacki-Shampine pair is first-same-as-last), the step it takes next (its own, from its error
    estimate), the cap on its steps (``longest`` from the ideal network, lowered by ``recap``)
    and whether it had a step rejected since the last ``recap``. ``circuit`` is the whole batch,
    built once: the kernels take the rows they evaluate."""

    def __init__(self, d: Design, parts: Parts, longest: float, implicit: bool) -> None:
        self.d, self.longest = d, longest
        self.circuit = built(d, parts)
        count = np.asarray(parts.resistors).shape[0]
        self.active = np.arange(count)
        self.implicit = np.full(count, implicit)  # whether its steps are Rosenbrock's
        self.took_rosenbrock = self.implicit.copy()  # per circuit of the whole batch
        self.v = np.zeros((count, d.problem.state_size))
        self.rates = self.circuit.rhs(self.v)
        self.step = np.full(count, longest)
        self.cap = np.full(count, longest)
        self.rejected = np.zeros(count, dtype=bool)
        self.taken = np.zeros(count)  # steps taken since the last recap ...
        self.reversed = np.zeros(count)  # ... and of those, steps whose rates point against the last's

    def keep(self, rows: np.ndarray) -> None:
        """Only the batch's rows ``rows`` (a mask) are integrated from now on."""
        self.active, self.v, self.rates = self.active[rows], self.v[rows], self.rates[rows]
        self.step, self.cap, self.rejected = self.step[rows], self.cap[rows], self.rejected[rows]
        self.taken, self.reversed, self.implicit = self.taken[rows], self.reversed[rows], self.implicit[rows]

    def recap(self, rows: np.ndarray) -> None:
        """Cap anew the steps of the batch's ``rows`` that, near rest (rate at most NEAR_REST of
        the force scale), show a step past their stability edge since the last recap: a
        rejected step (the state jitters at the error tolerance), capped then by the circuit's
        own linearisation at its state (``_own_caps``); or rates reversed at most steps taken (a
        two-step cycle of the step map the error estimate accepts, seen at the smoothed cone's
        vertex of an idle contact, whose curvature the linearisation beside it misses), capped
        then also at half the step. Such steps happen where the parts make a circuit faster
        than the ideal network. Far from rest, rejections are the error control following a
        transient, and a linearisation there says little about the rest. A circuit whose new
        cap is so short that Rosenbrock's steps cost less takes those from then on, uncapped
        (stable at any length)."""
        near = np.linalg.norm(self.rates[rows], axis=1) <= NEAR_REST * self.d.problem.force_scale
        cycling = self.reversed[rows] > 0.5 * np.maximum(self.taken[rows], 4)
        recapped = near & (self.rejected[rows] | cycling) & ~self.implicit[rows]
        rows, cycling = rows[recapped], cycling[recapped]
        if rows.size:
            own = _own_caps(self.circuit, self.active[rows], self.v[rows], self.longest)
            cap = np.where(cycling, np.maximum(np.minimum(own, self.step[rows] / 2), MIN_STEP), own)
            stiff = _rosenbrock_pays(cap, self.d.problem.state_size)
            self.implicit[rows[stiff]] = True
            self.took_rosenbrock[self.active[rows[stiff]]] = True
            self.cap[rows] = np.where(stiff, MAX_STEP, cap)
            self.step[rows] = np.minimum(self.step[rows], self.cap[rows])
        self.rejected[:] = False
        self.taken[:] = 0
        self.reversed[:] = 0

    def advance(self, span: float, motion: _Motion) -> None:
        """Integrate every circuit ``span`` time constants on, each with its own steps
        (``compiled_circuit.advance``), ``motion`` following every step."""
        left = np.full(len(self.active), float(span))
        track = (motion.path, motion.forces, motion.units, self.taken, self.reversed, self.rejected)
        control = (RTOL, float(self.d.problem.force_scale), *STEP_CHANGE)
        compiled_circuit.advance(
            self.active,
            self.v,
            self.rates,
            self.step,
            self.cap,
            left,
            track,
            self.circuit.arrays,
            control,
            self.implicit,
        )


def _integrate(d: Design, parts: Parts, how: Integration, progress=None) -> BatchRun:
    """The batch ``parts`` from zero, each circuit with its own error-controlled steps
    (``_Batch``), looking every CHECK_EVERY time constants at each circuit's rate and remaining
    motion (module docstring). A circuit that settled or ran away is finished: its state is kept
    from that check on, and it leaves the batch."""
    p = d.problem
    count = np.asarray(parts.resistors).shape[0]
    u = np.zeros((count, p.state_size))
    settled = np.zeros(count, dtype=bool)
    settle_time = np.full(count, np.nan)
    ran_away = np.zeros(count, dtype=bool)
    finished = np.zeros(count, dtype=bool)
    motion = _Motion(d, count)
    batch = _Batch(d, parts, how.longest_step, how.implicit)
    checks = np.minimum(CHECK_EVERY * np.arange(1, math.ceil(how.max_time / CHECK_EVERY) + 1), how.max_time)
    for k, t in enumerate(checks):
        batch.advance(t - (checks[k - 1] if k else 0.0), motion)
        motion.check(t, batch.active)
        v, active = batch.v, batch.active
        runaway = ~np.all(np.abs(v) <= how.bound, axis=1) & ~finished[active]
        speed = np.linalg.norm(batch.rates, axis=1)  # |du/dtau|
        slowing = _slowing(motion, active, v, batch.rates, _judged(d, how, v, t))
        now = ~finished[active] & ~runaway & ((speed <= how.settle_tol * p.force_scale) | slowing)
        settle_time[active[now]] = t
        settled[active[now]] = True
        u[active[now]] = v[now]
        ran_away[active[runaway]] = True
        finished[active[now | runaway]] = True
        if finished.all():
            break
        done = finished[active]
        if done.any():
            batch.keep(~done)
            motion.keep(~done)
        batch.recap(np.flatnonzero(~finished[batch.active]))
        if progress is not None and t in PROGRESS_AT:
            progress(
                f"tolerance: {t:g} RC of at most {how.max_time:g} ({how.method} steps up to {how.longest_step:.3g} RC), "
                f"{int(settled.sum())}/{count} settled"
            )
    still = ~finished[batch.active]
    u[batch.active[still]] = batch.v[still]
    return BatchRun(u, settled, settle_time, ran_away, batch.took_rosenbrock)


def monte_carlo(
    d: Design,
    tol: Tolerances | None = None,
    samples: int = 1000,
    seed: int = 0,
    settle_tol: float = SETTLED_RATE,
    max_time: float = DEFAULT_MAX_TIME,
    progress=None,
    resistors_in: str | None = None,
) -> MonteCarloResult:
    """``samples`` random circuits of the design (see the module docstring), each run for at most
    ``max_time`` time constants; ``resistors_in`` as for ``sample_parts``."""
    tol = (tol or Tolerances()).checked()
    if not (isinstance(samples, (int, np.integer)) and samples >= 1):
        raise ProblemError(f"--samples: must be a whole number >= 1, got {samples!r}")
    start = clock.perf_counter()
    p = d.problem
    parts = sample_parts(d, tol, int(samples), np.random.default_rng(seed), resistors_in)
    how = _integration(d, settle_tol, max_time, MONTE_CARLO_JUDGE_AFTER, JUDGE_AFTER)
    run = _integrate(d, parts, how, progress)
    u, settled, diverged = run.u, run.settled, run.ran_away
    x = d.forces(u[:, : 3 * p.m])  # newtons, whichever network the circuit builds
    x_star = d.optimum_forces()
    force_error = np.linalg.norm(x - x_star, axis=1) / np.linalg.norm(x_star)
    grasp = d.grasp
    equilibrium = np.linalg.norm(x @ grasp.G.T + grasp.wrench, axis=1) / grasp.force_scale
    resting = np.where(diverged[:, None], 0.0, u)
    circuit = built(d, parts)
    at_rail = circuit.at_rail(resting)
    still_moving = settled & (np.linalg.norm(circuit.rhs(resting), axis=1) > settle_tol * p.force_scale)
    return MonteCarloResult(
        int(samples),
        force_error,
        equilibrium,
        _slip_margin(d.grasp, x),
        settled,
        run.settle_time,
        still_moving,
        diverged,
        at_rail,
        float(_slip_margin(d.grasp, x_star)),
        clock.perf_counter() - start,
        tol,
        how.longest_step,
        how.method,
        run.rosenbrock,
        how.max_time,
    )


# --- sensitivity -----------------------------------------------------------------------------
GROUPS = {
    "resistors": ("resistor",),
    "capacitors": ("capacitor",),
    "op-amp gain": ("opamp_gain_min", "opamp_gain_max"),
    "op-amp offset": ("opamp_offset",),
    "multiplier gain": ("multiplier_gain",),
    "multiplier offset": ("multiplier_offset",),
}


@dataclass
class Sensitivity:
    """Per component group: the force error with only that group's tolerance (others ideal)."""

    rows: list[tuple[str, float, float, float]]  # (group, rms force error, 95 % force error, settled share)

    def text(self) -> str:
        lines = [
            "sensitivity (one group at a time, the others ideal), largest first:",
            f"  {'group':<42} {'rms force error':>16} {'95% force error':>16} {'settled':>8}",
        ]
        lines += [f"  {g:<42} {rms:16.3e} {p95:16.3e} {share:8.1%}" for g, rms, p95, share in self.rows]
        return "\n".join(lines)


def sensitivity(
    d: Design, tol: Tolerances | None = None, samples: int = 200, seed: int = 0, settle_tol: float = SETTLED_RATE
) -> Sensitivity:
    """Rank the component groups by the force error each causes alone; the resistors also by
    where they sit (RESISTOR_GROUPS)."""
    tol = (tol or Tolerances()).checked()
    runs: list[tuple[str, Tolerances, str | None]] = [
        (group, replace(IDEAL_PARTS, **{name: getattr(tol, name) for name in names}), None)
        for group, names in GROUPS.items()
    ]
    present = {resistor_group(r) for r in d.resistors}
    runs += [
        (f"  resistors: {where}", replace(IDEAL_PARTS, resistor=tol.resistor), where)
        for where in RESISTOR_GROUPS
        if where in present
    ]
    rows = []
    for group, alone, where in runs:
        result = monte_carlo(d, alone, samples, seed, settle_tol, resistors_in=where)
        err = result.force_error[result.settled]
        rms = float(np.sqrt(np.mean(err**2))) if err.size else math.inf
        p95 = float(np.percentile(err, 95)) if err.size else math.inf
        rows.append((group, rms, p95, result.settled_share))
    groups = sorted((r for r in rows if not r[0].startswith(" ")), key=lambda r: -r[1])
    parts_of_resistors = sorted((r for r in rows if r[0].startswith(" ")), key=lambda r: -r[1])
    ordered = []
    for row in groups:  # the resistor breakdown right under the resistors' row
        ordered.append(row)
        if row[0] == "resistors":
            ordered += parts_of_resistors
    return Sensitivity(ordered)


SLIP_PLOT_FLOOR = -5.0  # slip margins below this (a nearly idle finger with a large ratio) share one bin


def histogram_png(result: MonteCarloResult, path) -> None:
    """Four histograms: force error, equilibrium residual (log10), slip margin, settling time
    (settled circuits with a finite slip margin; a pulling finger has none)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = result.settled & np.isfinite(result.slip_margin)  # -inf: a contact pulls (no slip ratio)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    panels = [
        (np.log10(np.maximum(result.force_error[ok], 1e-300)), "log10 force error |x - x*| / |x*|"),
        (
            np.log10(np.maximum(result.equilibrium_residual[ok], 1e-300)),
            "log10 equilibrium residual |Gx + f| / f_scale",
        ),
        (
            np.maximum(result.slip_margin[ok], SLIP_PLOT_FLOOR),
            f"Coulomb slip margin (>= 0 holds; below {SLIP_PLOT_FLOOR:g} shown at {SLIP_PLOT_FLOOR:g})",
        ),
        (result.settle_time[ok], "settling time (RC)"),
    ]
    for ax, (values, label) in zip(axes.flat, panels):
        ax.hist(values, bins=100, color="#4477aa")
        ax.set_xlabel(label)
        ax.set_ylabel("circuits")
    axes.flat[2].axvline(result.ideal_slip_margin, color="k", ls="--", label="ideal circuit")
    axes.flat[2].legend()
    fig.suptitle(
        f"{result.samples} circuits, {result.settled_share:.2%} settled, {np.count_nonzero(ok)} plotted "
        f"(resistors +-{result.tolerances.resistor:.1%}, op-amp gain {result.tolerances.opamp_gain_min:.0e}.."
        f"{result.tolerances.opamp_gain_max:.0e})"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def dropped_weight_effect(d: Design) -> str:
    """The force error |x - x*| / |x*| of the circuit with exact parts and ideal op-amps, where
    the only departure from the ideal network is the weights ``design`` dropped, in words."""
    p = d.problem
    try:
        u, settled, _, _, how = run_batch(d, nominal_parts(d).batch_of_one())
    except ProblemError as err:
        return f"could not be simulated ({err})"
    if not settled[0]:
        return f"unknown: the circuit with exact parts did not settle within {how.max_time:g} RC"
    x, x_star = d.forces(u[0, : 3 * p.m]), d.optimum_forces()
    return f"{np.linalg.norm(x - x_star) / np.linalg.norm(x_star):.3g} (relative, exact parts)"


def coulomb_warning(d: Design) -> str | None:
    """A sentence when the optimum of the circuit's friction model slips under Coulomb's law with
    the grasp's own mu (the paraboloid does for small forces), else None."""
    ratios = d.grasp.coulomb_ratio(d.optimum_forces(), unloaded=IDLE_SHARE)
    worst = int(np.argmax(ratios))
    if ratios[worst] <= 1.0:
        return None
    return (
        f"note: the {d.problem.friction.name} model's optimum slips under Coulomb friction: contact {worst + 1} "
        f"needs {ratios[worst]:.3g} times the friction it has (use --friction cone or pyramid:K for forces that hold)"
    )


def design_report(d: Design) -> str:
    """What the automatic design chose and what it costs, for every hardware command."""
    s = d.scaling
    lines = [
        f"design: {d.volts_per_newton:g} V/N, C = {d.capacitor:g} F, R0 = {d.r0:.4g} ohm, rails +-{s.rail:g} V, "
        f"lengths in units of {length_unit(d.grasp):g} m, "
        f"friction margin {s.friction_margin:.1%}",
        network_line(d),
    ]
    lines += [f"note: {n}" for n in d.notes]
    if d.dropped:
        lines.append(f"note: the dropped weights' effect on the forces: {dropped_weight_effect(d)}")
    warning = coulomb_warning(d)
    if warning:
        lines.append(warning)
    return "\n".join(lines)
