"""Monte Carlo over component tolerances, vectorised over thousands of circuits.

Each sample is one op-amp circuit of ``circuit.hardware.components.design`` built from parts drawn at
random (``Tolerances``), turned into non-ideal Fig. 1 blocks by ``components.opamp_nonideal``
(with the op-amps' rails, so a node that would leave them saturates) and run as ONE batched circuit
(``BatchedCircuit``: per-circuit weights, gains, leaks and offsets). The batch
is integrated from zero (every capacitor discharged) with classical Runge-Kutta steps in the
dimensionless time tau = lam t, so what is measured is what the circuit does: it settles or it
does not. Every 5 time constants each circuit is checked; it has settled at the first check where

- its rate |du/dtau| / force_scale is at most ``tol`` (SETTLED_RATE), or
- from JUDGE_AFTER on, its remaining motion is small: the path its forces x (newtons,
  ``Design.forces``) travelled, followed at every Runge-Kutta step, over the last WINDOW of the
  elapsed time (d1) and the WINDOW before (d2) is a geometric decay r = d1 / d2 < 1 that leaves
  d1 r / (1 - r) <= SETTLE_SHARE of the forces' size to go (``spice.remaining_motion``'s rule and
  constants, on the path instead of the displacement, so that no oscillation between two checks
  looks like rest); d1 itself is at most SETTLE_SHARE of that size; and the whole state's rate
  now, over one more window, is at most SETTLE_SHARE of the size of x (so no integrator still
  moves fast where the forces do not). Moves that do not shrink (r >= 1) are never settled.

The windows are shares of the elapsed time (as for ``netlist --run``), so they grow with the run
and outlast every mode faster than the one being extrapolated. A settled circuit is no longer
integrated (the batch shrinks): its state at that check is kept, with no extrapolation to its
limit, so one settled by its remaining motion is, by that estimate, within SETTLE_SHARE of its
limit (force errors resolved to about 1e-3 relative, far below the 1e-2 .. 1e-1 the tolerances
cause), one settled by its rate to about its rate times its slowest time constant. Its settling
time (time constants RC) is that check's time: for the remaining motion an upper bound of when
it came within SETTLE_SHARE of its limit, never below JUDGE_AFTER. A circuit that meets neither
test by ``max_time`` has not settled.

Measures, each against the ideal problem (the true G, the true load):

    force error           |x - x*| / |x*|, x* the reference optimum
    equilibrium residual  |G x + f_ext| / force_scale (how far the object is from balance)
    slip margin           1 - max_i |t_i| / (mu_i n_i) over the loaded contacts (force above
                          IDLE_SHARE * force_scale): Coulomb holds where it is >= 0; -inf when a
                          loaded contact pulls (negative normal force), which no fingertip can

Distributions of the draws: resistors and capacitors uniform within +-tolerance, op-amp DC gain
log-uniform in [gain_min, gain_max] (each op-amp its own), offsets uniform within +-offset.
"""

from __future__ import annotations

import math
import time as clock
from dataclasses import asdict, dataclass, replace

import numpy as np

from circuit.hardware.built_circuit import BatchedCircuit, slew_limit
from circuit.hardware.components import Design, Parts, length_unit, network_line, nominal_parts, opamp_nonideal
from circuit.hardware.parts import AD633, OPA4192
from circuit.hardware.spice import SETTLE_SHARE, WINDOW
from circuit.network import network_rhs
from circuit.problem import ProblemError
from circuit.reference import reference_solve

TARGET_SECONDS = 60.0  # the budget: 10,000 circuits of the paper example in under this
SETTLED_RATE = 1e-9  # a circuit has settled when |du/dtau| is below this times the force scale
DEFAULT_MAX_TIME = 4000.0  # time constants: a pyramid's slowest circuits settle in about 3000
MAX_STEP = 2.0  # time constants, the longest Runge-Kutta step tried
MIN_STEP = 2e-3  # ... and the shortest: 2 million steps for DEFAULT_MAX_TIME
DIVERGED = 1e3  # a state this many times the optimum's largest value has run away
IDLE_SHARE = 0.02  # a contact with less force than this share of the force scale carries nothing (idle)
RETRIES = 3  # a runaway circuit is run again with the step halved, this many times
STEP_SAFETY = 1.5  # the step must stay stable for modes this much faster than the ideal circuit's
# time constants before the remaining motion is judged: 94 % of the paper grasp's toleranced
# circuits (10,000, the commands' 10 % margin; all of 500 without it) meet the rate test before
# this and keep its finer resolution; the windows (0.1 of the elapsed time, >= 100 RC) then
# outlast every mode but the slowest
JUDGE_AFTER = 1000.0
DROP_SHARE = 0.1  # the batch is recompiled without its finished circuits once they are this share of it


@dataclass(frozen=True)
class Tolerances:
    """Part tolerances (see the module docstring for the distributions).

    resistor, capacitor      relative (0.01 = 1 %)
    opamp_gain_min/max       DC open-loop gain range (inf, inf: ideal op-amps)
    opamp_offset             input offset voltage, V
    multiplier_gain          relative gain error of the processors' multipliers
    multiplier_offset        output offset of the processors, V
    """

    resistor: float = 0.01
    capacitor: float = 0.05
    opamp_gain_min: float = OPA4192.gain_min
    opamp_gain_max: float = OPA4192.gain_typ
    opamp_offset: float = OPA4192.offset_max
    multiplier_gain: float = AD633.gain_error_max
    multiplier_offset: float = 5e-3  # the AD633's typical output offset (its 50 mV maximum is trimmed out)

    def checked(self) -> Tolerances:
        for name in ("resistor", "capacitor", "opamp_offset", "multiplier_gain", "multiplier_offset"):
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


IDEAL_PARTS = Tolerances(0.0, 0.0, math.inf, math.inf, 0.0, 0.0, 0.0)


RESISTOR_GROUPS = ("weights Q, G, G'", "load f_ext, q", "processor inputs", "inverters", "y clamps")


def _optimum(problem) -> np.ndarray:
    """The reference optimum x* the force errors are measured against."""
    solution = reference_solve(problem)
    if solution.x is None:
        raise ProblemError(f"the grasp problem is {solution.status}: there is no optimum to compare the circuit with")
    return solution.x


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
    )


def _step_size(problem, state):
    """The RK4 step (tau units): the longest that keeps every mode of the ideal network's
    linearisation at ``state`` stable with eigenvalues inflated by STEP_SAFETY (room for the
    parts' spread). The equilibria of the RK4 map are exactly those of the circuit, so a long
    step changes the path, not where it settles."""
    n = problem.state_size
    h = 1e-7 * max(1.0, float(np.abs(state).max()))
    base = network_rhs(problem, state)
    jac = np.empty((n, n))
    for i in range(n):
        shifted = state.copy()
        shifted[i] += h
        jac[:, i] = (network_rhs(problem, shifted) - base) / h
    modes = np.linalg.eigvals(jac) * STEP_SAFETY
    modes = modes[np.abs(modes) > 1e-9]
    # long steps on a fine grid, then shorter ones on a coarse one, down to MIN_STEP
    for step in np.concatenate([np.linspace(MAX_STEP, MAX_STEP / 40, 80), np.geomspace(MAX_STEP / 44, MIN_STEP, 40)]):
        z = step * modes
        if np.all(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) <= 1.0):
            return float(step)
    fastest, slowest = float(np.abs(modes).max()), float(np.abs(modes).min())
    raise ProblemError(
        f"tolerance: this grasp's network is too stiff to simulate: its modes run from {fastest / STEP_SAFETY:.3g} "
        f"to {slowest / STEP_SAFETY:.3g} per time constant, so a stable step would be below {MIN_STEP:.3g} RC "
        f"and the circuit would need about {3 * STEP_SAFETY / slowest:.3g} RC to settle; no Monte Carlo is run "
        f"(the built circuit is as slow; --friction pyramid:K or cone gives another network)"
    )


def _subset(parts: Parts, index) -> Parts:
    """The parts of the circuits ``index`` of a batch (values shared by all circuits stay shared)."""
    fields = {}
    for name, value in vars(parts).items():
        value = np.asarray(value)
        fields[name] = value[index] if value.ndim > 1 else value  # one row of parts is shared
    return Parts(**fields)


@dataclass
class MonteCarloResult:
    """Per-circuit measures (arrays of length ``samples``) and how the run went."""

    samples: int
    force_error: np.ndarray
    equilibrium_residual: np.ndarray
    slip_margin: np.ndarray
    settled: np.ndarray
    settle_time: np.ndarray  # time constants; nan where not settled
    diverged: np.ndarray  # ran away (unstable)
    saturated: np.ndarray  # some node at a rail at the end
    ideal_slip_margin: float
    seconds: float
    tolerances: Tolerances
    step: float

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
            "tolerances": asdict(self.tolerances),
        }

    def text(self) -> str:
        s = self.summary()
        lines = [
            f"Monte Carlo: {self.samples} circuits in {self.seconds:.1f} s "
            f"(RK4, step {self.step:.3g} RC); {s['settled_share']:.2%} settled, "
            f"{s['diverged_share']:.2%} ran away (unstable), {s['saturated_share']:.2%} end with a node at "
            f"a rail"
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


def run_batch(d: Design, parts: Parts, tol: float = SETTLED_RATE, max_time: float = DEFAULT_MAX_TIME, progress=None):
    """Integrate the batch of circuits built from ``parts`` from zero. Returns (u (B, n) at the
    end, settled (B,), settle time (B,) in time constants, diverged (B,), step).

    A circuit whose state exceeds DIVERGED times the optimum's largest value has run away; one
    whose integrator reaches a rail may be running away into it. Either may be the Runge-Kutta
    step, too long for this circuit's own modes, so it is run again from zero with half the
    step, up to RETRIES times. A rail counts only when the ideal optimum itself is inside the
    rails (otherwise every circuit saturates for real); after the retries a rail is just a rail
    (the state is held there, as in the circuit) and only a state past DIVERGED is reported as
    diverged. ``step`` is the first, longest step."""
    p = d.problem
    ref = reference_solve(p)
    if ref.status != "optimal":
        raise ProblemError(f"problem: the reference solver finds no optimum ({ref.status}: {ref.message})")
    count = np.asarray(parts.resistors).shape[0]
    first_step = _step_size(p, ref.state)
    bound = DIVERGED * max(float(np.abs(ref.state).max()), p.force_scale)
    optimum_inside = bool(np.all(np.abs(ref.state) * d.state_scale() < d.scaling.rail))
    u = np.zeros((count, p.state_size))
    settled = np.zeros(count, dtype=bool)
    settle_time = np.full(count, np.nan)
    pending = np.arange(count)
    for attempt in range(RETRIES + 1):
        h = first_step / 2**attempt
        rails_suspect = attempt < RETRIES and optimum_inside
        run = _integrate(d, parts, pending, Integration(h, tol, max_time, bound, rails_suspect), progress)
        u[pending], settled[pending], settle_time[pending] = run.u, run.settled, run.settle_time
        pending = pending[run.ran_away]
        if pending.size == 0:
            break
        if progress is not None and attempt < RETRIES:
            progress(f"tolerance: {pending.size} circuits ran away at step {h:.3g} RC; again with {h / 2:.3g} RC")
    diverged = np.zeros(count, dtype=bool)
    diverged[pending] = True
    return u, settled, settle_time, diverged, first_step


def saturated(d: Design, parts: Parts, u) -> np.ndarray:
    """Which circuits of the batch have some node at a rail in state u (B, n)."""
    return BatchedCircuit(d.problem, opamp_nonideal(d, parts, rails=True), slew_limit(d)).at_rail(u)


@dataclass(frozen=True)
class Integration:
    """How ``_integrate`` runs: the RK4 step (time constants), the settling rate, the longest time
    (time constants), the state bound past which a circuit has run away, and whether reaching a
    rail counts as running away (see ``run_batch``)."""

    step: float
    settle_tol: float
    max_time: float
    bound: float
    rails_suspect: bool


@dataclass
class BatchRun:
    """What ``_integrate`` found for its circuits: final states, settled, settling time (time
    constants, nan if not settled) and which ran away."""

    u: np.ndarray
    settled: np.ndarray
    settle_time: np.ndarray
    ran_away: np.ndarray


class _Motion:
    """The path the forces of every circuit of an ``_integrate`` run have travelled (newtons,
    ``Design.forces``, summed over every Runge-Kutta step, so no oscillation hides between two
    checks), kept at each check, with the test of the module docstring on it."""

    def __init__(self, d: Design, count: int) -> None:
        self.d, self.n_x = d, 3 * d.problem.m
        self.path = np.zeros(count)  # travelled so far, for the rows of the batch being integrated
        self.forces = np.zeros((count, self.n_x))  # ... and where they are now (zero at the start)
        self.times = [0.0]
        self.paths = [np.zeros(count)]  # the path of every circuit at each check

    def step(self, v: np.ndarray) -> None:
        """Follow the batch's new states v (its rows as in the last ``keep``)."""
        forces = self.d.forces(v[:, : self.n_x])
        self.path += np.linalg.norm(forces - self.forces, axis=1)
        self.forces = forces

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


def _slowing(motion: _Motion, active: np.ndarray, v: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """The remaining-motion test (module docstring) on the batch's rows: from JUDGE_AFTER on, the
    forces' path says they are within SETTLE_SHARE of their limit, and the whole state's speed
    |du/dtau| now, over one more window, is at most SETTLE_SHARE of the size of x (both in the
    network's units, as for the rate test). The multipliers count: where more constraints of a
    contact are active than its force has components (a pyramid's idle contact at its vertex),
    offsets drift them along directions that leave the forces as they are, until one reaches 0
    and the forces move again (measured: 3e-3 of the optimum, against ngspice run longer)."""
    t = motion.times[-1]
    if t < JUDGE_AFTER:
        return np.zeros(len(active), dtype=bool)
    ahead = speed * WINDOW * t <= SETTLE_SHARE * np.linalg.norm(v[:, : motion.n_x], axis=1)
    return ahead & motion.settled(active)


def _integrate(d: Design, parts: Parts, index: np.ndarray, how: Integration, progress=None) -> BatchRun:
    """RK4 from zero for the circuits ``index`` of the batch ``parts``, looking every 5 time
    constants at each circuit's rate and remaining motion (module docstring). A circuit that
    settled or ran away is finished: its state is kept from that check on, and once finished
    circuits are DROP_SHARE of the batch (or one ran away) the rest are recompiled without them."""
    p = d.problem
    count = len(index)
    state_rail = d.scaling.rail / d.state_scale() * (1.0 - 1e-12)
    h = how.step
    steps = int(math.ceil(how.max_time / h))
    check_every = max(1, int(round(5.0 / h)))  # every 5 time constants
    report_every = max(1, steps // 10)
    u = np.zeros((count, p.state_size))
    settled = np.zeros(count, dtype=bool)
    settle_time = np.full(count, np.nan)
    ran_away = np.zeros(count, dtype=bool)
    finished = np.zeros(count, dtype=bool)
    motion = _Motion(d, count)

    def compiled(rows):
        return BatchedCircuit(p, opamp_nonideal(d, _subset(parts, index[rows]), rails=True), slew_limit(d))

    active = np.arange(count)
    circuit = compiled(active)
    v = u[active]
    for k in range(1, steps + 1):
        with np.errstate(over="ignore", invalid="ignore"):
            v = _rk4_step(circuit, v, h)
            motion.step(v)
        if k % check_every == 0 or k == steps or not np.all(np.isfinite(v)):
            over = ~np.all(np.abs(v) <= how.bound, axis=1)  # NaN counts as runaway
            if how.rails_suspect:
                over |= np.any(np.abs(v) >= state_rail, axis=1)
            v = np.where(over[:, None], 0.0, v)
            open_rows = ~finished[active]
            runaway = over & open_rows
            ran_away[active[runaway]] = True
            motion.check(k * h, active)
            speed = np.linalg.norm(circuit.rhs(v), axis=1)  # |du/dtau|
            slowing = _slowing(motion, active, v, speed)
            now = open_rows & ~over & ((speed <= how.settle_tol * p.force_scale) | slowing)
            settle_time[active[now]] = k * h
            settled[active[now]] = True
            u[active[now]] = v[now]
            finished[active[now | runaway]] = True
            if finished.all():
                break
            done = finished[active]
            if runaway.any() or done.mean() >= DROP_SHARE:
                active, v = active[~done], v[~done]
                motion.keep(~done)
                circuit = compiled(active)
        if progress is not None and k % report_every == 0:
            progress(
                f"tolerance: {100 * k // steps}% of {how.max_time:g} RC (step {h:.3g} RC), "
                f"{int(settled.sum())}/{count} settled"
            )
    still = ~finished[active]
    u[active[still]] = v[still]
    return BatchRun(u, settled, settle_time, ran_away)


def _rk4_step(circuit, v, h):
    """One classical Runge-Kutta step; rows that overflow come back as NaN (found by the caller)."""
    bad = np.zeros(v.shape[0], dtype=bool)
    stages = []
    point = v
    for weight in (0.5, 0.5, 1.0, None):
        finite = np.isfinite(point)
        if not finite.all():  # the circuit refuses NaN: evaluate the overflowed rows at 0, drop them below
            bad |= ~finite.all(axis=1)
            point = np.where(bad[:, None], 0.0, point)
        rate = circuit.rhs(point)
        stages.append(rate)
        if weight is not None:
            point = v + weight * h * rate
    k1, k2, k3, k4 = stages
    out = v + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    out[bad] = np.nan
    return out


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
    """``samples`` random circuits of the design (see the module docstring); ``resistors_in`` as
    for ``sample_parts``."""
    tol = (tol or Tolerances()).checked()
    if not (isinstance(samples, (int, np.integer)) and samples >= 1):
        raise ProblemError(f"--samples: must be a whole number >= 1, got {samples!r}")
    start = clock.perf_counter()
    p = d.problem
    parts = sample_parts(d, tol, int(samples), np.random.default_rng(seed), resistors_in)
    u, settled, settle_time, diverged, h = run_batch(d, parts, settle_tol, max_time, progress)
    x = d.forces(u[:, : 3 * p.m])  # newtons, whichever network the circuit builds
    x_star = d.forces(_optimum(p))
    force_error = np.linalg.norm(x - x_star, axis=1) / np.linalg.norm(x_star)
    grasp = d.grasp
    equilibrium = np.linalg.norm(x @ grasp.G.T + grasp.wrench, axis=1) / grasp.force_scale
    at_rail = saturated(d, parts, np.where(diverged[:, None], 0.0, u))
    return MonteCarloResult(
        int(samples),
        force_error,
        equilibrium,
        _slip_margin(d.grasp, x),
        settled,
        settle_time,
        diverged,
        at_rail,
        float(_slip_margin(d.grasp, x_star)),
        clock.perf_counter() - start,
        tol,
        h,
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
        u, settled, _, _, _ = run_batch(d, nominal_parts(d).batch_of_one())
    except ProblemError as err:
        return f"could not be simulated ({err})"
    if not settled[0]:
        return f"unknown: the circuit with exact parts did not settle within {DEFAULT_MAX_TIME:g} RC"
    x, x_star = d.forces(u[0, : 3 * p.m]), d.forces(_optimum(p))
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
