"""From a grasp problem to real components: time and magnitude scaling, the op-amp circuit's
resistors, E-series rounding and the bill of materials.

Scaling (as on an analog computer). Node voltages are the network's signals times a scale:

    X = a x,   Z = a z,   Y = b y        a = volts_per_newton (V/N), b = volts_per_multiplier

(z's torque rows, in N per length unit, use the same a; y is dimensionless for the paraboloid and
a force for the cone and the pyramid). Equation (4) in volts, with lam = 1/(R0 C):

    dX/dt = lam ( -Q X - a q - a grad_g(x) y + G' Z )
    dY/dt = lam ( max(Y + b g(x), 0) - Y ) = lam max(b g(x), -Y)
    dZ/dt = lam ( -G X - a f_ext )

Every integrator is an inverting op-amp integrator (capacitor C in the feedback path, the
non-inverting input grounded). A term c * s of its rate equation (c a dimensionless weight,
s a node voltage) is a resistor R0 / |c| from s itself when c < 0, or from the inverted signal
-s (a unity inverter) when c > 0: the integrator adds its input currents, so the summers of
Fig. 1 before the integrators (sum_x, sum_dy, sum_z) are its virtual ground.

The y stage (Fig. 1's sum_y, limiter and sum_dy) is built in the second form, max(b g, -Y), by a
precision clamp: the g processor gives gn = -b g; Y reaches the clamp node v through Rs, and int_y
reads v through R0; an op-amp follower of gn with a diode (anode at v, cathode at its output) pulls
v down to gn whenever k Y would be above it. So v = min(gn, k Y), k = R0 / (R0 + Rs), and

    dY/dt = -lam v = lam max(b g, -k Y).

Its equilibria are Fig. 1's whatever the parts: active (Y > 0) needs g = 0, inactive needs Y = 0.
The first form needs a summer Y + b g and the integrator's own -Y to cancel: a 1 % mismatch of
their resistors moves each active constraint by 1 % of its multiplier, which on real grasps was
the largest force error of the Monte Carlo (docs/hardware.md). k only sets how fast an inactive
multiplier decays (k lam instead of lam).

Processors (paraboloid): g_i = (b Vm / a^2) (X1 X1 / Vm + X2 X2 / Vm) - (mu b / a) X3 and
a grad_g y = ((2 Vm / b) X1 Y / Vm, (2 Vm / b) X2 Y / Vm, -(mu a / b) Y), with analog multipliers
of scale Vm (an AD633 gives X Y / 10 V). The cone needs a square root and two dividers per
contact; the pyramid's processors are resistor networks (g and grad_g are linear).

Finite op-amp gain A (the model used to predict the op-amp circuit, ``opamp_nonideal``). For an
inverting integrator with input conductances G_j, KCL at the inverting input (at -Vout/A) gives

    dVout/dt = lam * A / (A + 1) * ( sum_j c_j s_j - (R0 sum_j G_j / A) Vout )

a gain error A/(A+1) - 1 and a leak R0 sum_j G_j / A (in units of lam); an inverter or summer of
noise gain NG = 1 + sum Rf/R_j has gain -(Rf/R_j) / (1 + NG/A). These are the ``NonIdeal``
fields of ``circuit.blocks``; an input offset voltage Vos of an integrator adds R0 sum_j G_j Vos
to its input, of an inverter NG Vos to its output.

Units: ohms, farads, volts, seconds; lam in 1/s.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from circuit.blocks import NonIdeal
from circuit.diagram import fig1_diagram, inventory, nonzero_weights
from circuit.envelope import LoadEnvelope
from circuit.friction import Cone
from circuit.preconditioning import Design as NetworkDesign
from circuit.preconditioning import design as network_design
from circuit.preconditioning import envelope_bounds, envelope_vertices
from circuit.problem import GraspProblem, ProblemError

# --- E-series ----------------------------------------------------------------------------------
# E12 and E24 keep historical values that the formula 10^(i/N) does not give (2.7, 3.3, 4.7, ...),
# so they are listed; E48 and E96 are the formula rounded to three significant digits.
E12 = (1.0, 1.2, 1.5, 1.8, 2.2, 2.7, 3.3, 3.9, 4.7, 5.6, 6.8, 8.2)
E24 = (
    1.0,
    1.1,
    1.2,
    1.3,
    1.5,
    1.6,
    1.8,
    2.0,
    2.2,
    2.4,
    2.7,
    3.0,
    3.3,
    3.6,
    3.9,
    4.3,
    4.7,
    5.1,
    5.6,
    6.2,
    6.8,
    7.5,
    8.2,
    9.1,
)
E_SERIES = {
    "E12": E12,
    "E24": E24,
    "E48": tuple(round(10 ** (i / 48), 2) for i in range(48)),
    "E96": tuple(round(10 ** (i / 96), 2) for i in range(96)),
}
SERIES_TOLERANCE = {"E12": 0.10, "E24": 0.05, "E48": 0.02, "E96": 0.01}  # the usual part tolerance


def e_series_round(value, series: str = "E96"):
    """The nearest value of the series (nearest in ratio), for a number or an array of them > 0."""
    if series not in E_SERIES:
        raise ProblemError(f"series: expected one of {', '.join(E_SERIES)}, got {series!r}")
    value = np.asarray(value, dtype=float)
    if np.any(~np.isfinite(value)) or np.any(value <= 0):
        raise ProblemError("value: E-series rounding needs finite values > 0")
    decade = np.floor(np.log10(value))
    mantissa = value / 10.0**decade
    table = np.array(E_SERIES[series] + (10.0,))  # 10 closes the decade
    ratio = np.abs(np.log(mantissa[..., None] / table))
    rounded = table[np.argmin(ratio, axis=-1)] * 10.0**decade
    return float(rounded) if rounded.ndim == 0 else rounded


# --- design limits -----------------------------------------------------------------------------
# The y clamp's Rs is this share of R0 (at least R_MIN): an inactive multiplier decays at
# lam R0 / (R0 + Rs); a smaller Rs would load the clamp's op-amp with more current.
CLAMP_SHARE = 0.1
R_MIN, R_MAX = 1e3, 10e6  # ohms: below, op-amp outputs overload; above, bias currents and leakage dominate
C_MIN, C_MAX = 100e-12, 10e-6  # farads: below, stray capacitance; above, no film capacitors
R0_TARGET = 47e3  # ohms, where the unit resistor is placed when the weights leave room
BANDWIDTH_MARGIN = 100  # lam must be this far below the op-amp's unity-gain frequency (rad/s)
# A weight below this share of the circuit's largest is dropped (no resistor): R_MIN / R_MAX, the
# span one resistor range can realise. Its effect on the force error is computed and reported
# (``circuit.hardware.tolerance.dropped_weight_effect``), never hidden.
DROP_RATIO = R_MIN / R_MAX
# The automatic volts per newton: the envelope's peak node estimate (``peak_estimate``) times this
# safety factor must fit within HEADROOM of the rails. On the seeded real grasps of
# ``circuit.hardware.real_grasps`` the float model's true peak is 0.05 - 2.3 times the estimate.
PEAK_SAFETY = 2.5
# Forces are computed for mu reduced by this share, so that the parts' spread does not push a
# contact out of Coulomb's cone: the Monte Carlo's 99th-percentile slip-ratio error on the paper's
# example and the real grasps is a few per cent (docs/hardware.md section 4).
FRICTION_MARGIN = 0.1
MARGIN_FLOOR = 0.005  # a grasp that cannot hold its load with this margin is designed with none


@dataclass(frozen=True)
class Scaling:
    """The designer's choices; None means "chosen for the grasp and its load envelope".

    lam                    1/RC of the integrators (1/s)
    volts_per_newton       a: node volts per newton of force (and per unit of z); None: automatic
    volts_per_multiplier   b: node volts per unit of y (default: a numerically)
    rail                   the op-amps' output swing, +-rail volts (e.g. 12 V on +-15 V supplies)
    multiplier_scale       Vm: an analog multiplier gives X Y / Vm (10 V for an AD633)
    capacitor              the integrators' C (F); None: the E12 value that fits every weight
    gbw                    op-amps' unity-gain frequency (Hz), to check that lam is slow enough
    friction_margin        forces are designed for mu * (1 - friction_margin) (0 <= margin < 1)
    """

    lam: float = 1000.0
    volts_per_newton: float | None = None
    volts_per_multiplier: float | None = None
    rail: float = 12.0
    multiplier_scale: float = 10.0
    capacitor: float | None = None
    gbw: float = 10e6
    friction_margin: float = 0.0  # the commands use FRICTION_MARGIN

    def checked(self) -> Scaling:
        for name in ("lam", "rail", "multiplier_scale", "gbw"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ProblemError(f"{name}: must be a finite number > 0, got {value!r}")
        for name in ("volts_per_newton", "volts_per_multiplier", "capacitor"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ProblemError(f"{name}: must be a finite number > 0, got {value!r}")
        margin = self.friction_margin
        if not (isinstance(margin, (int, float)) and math.isfinite(margin) and 0 <= margin < 1):
            raise ProblemError(f"friction_margin: must be a number in [0, 1), got {margin!r}")
        if self.lam > 2 * math.pi * self.gbw / BANDWIDTH_MARGIN:
            raise ProblemError(
                f"lam: {self.lam:g} 1/s is too fast for op-amps of {self.gbw:g} Hz unity-gain "
                f"frequency (keep lam <= 2 pi GBW / {BANDWIDTH_MARGIN} = "
                f"{2 * math.pi * self.gbw / BANDWIDTH_MARGIN:g} 1/s)"
            )
        return self


@dataclass(frozen=True)
class Resistor:
    """One resistor of the op-amp circuit.

    ref      reference designator, R1, R2, ...
    amp      the amplifier it feeds (``Amplifier``)
    role     'in' (input resistor) or 'fb' (feedback resistor)
    source   the netlist node it comes from ('x3', 'xn3' = -x3, 'zn2', 'p1', 'v1', 'q1', 'f4', ...)
    signal   the signal it carries ('x3' for both x3 and xn3; source != signal: inverted)
    weight   the signed weight c it realises (R = R0 / |c|); for inverters, the gain
    ohms     the exact value; ``rounded`` its E-series value
    """

    ref: str
    amp: Amplifier
    role: str
    source: str
    signal: str
    weight: float
    ohms: float
    rounded: float


@dataclass(frozen=True, order=True)
class Amplifier:
    """An op-amp stage: ``kind`` 'int' (the integrator of state node ``node``), 'inv' (the unity
    inverter of ``node``) or 'clamp' (the y stage of constraint ``node`` = 'y<k>', module docstring)."""

    kind: str
    node: str

    def __str__(self) -> str:
        return f"{self.kind}:{self.node}"


def clamp_resistor(d: Design) -> float:
    """The clamps' Rs as designed (ohms, before rounding)."""
    return next(r.ohms for r in d.resistors if r.amp.kind == "clamp")


def far_end(r: Resistor) -> str:
    """The node a resistor's other end joins (its first end is ``r.source``): its amplifier's
    inverting input, n_<node> for an integrator and ni_<node> for an inverter, or for a clamp's
    Rs the clamp node v<k>."""
    return {"int": f"n_{r.amp.node}", "inv": f"ni_{r.amp.node}", "clamp": f"v{r.amp.node[1:]}"}[r.amp.kind]


def state_nodes(problem: GraspProblem) -> list[str]:
    """Netlist node names of the integrators' outputs, in the order of u = (x, y, z)."""
    return (
        [f"x{j + 1}" for j in range(3 * problem.m)]
        + [f"y{k + 1}" for k in range(problem.n_g)]
        + [f"z{r + 1}" for r in range(6)]
    )


def integrator_inputs(problem: GraspProblem):
    """For each state node, the terms (weight c, source node) of its rate equation in volts,
    before the choice of polarity: 'x<j>', 'z<r>', 'p<i>' (a grad_g y), 'v<k>' (the clamp node,
    min(-b g, k Y)), 'q<i>' (a q) and 'f<r>' (a f_ext). Zero weights (circuit.diagram.nonzero_weights)
    are left out: they are no component."""
    m, n_g = problem.m, problem.n_g
    Q, G = problem.Q, problem.G
    q_used, g_used = nonzero_weights(Q), nonzero_weights(G)
    terms = {}
    for i in range(3 * m):
        row = [(-Q[i, j], f"x{j + 1}") for j in range(3 * m) if q_used[i, j]]
        row.append((-1.0, f"p{i + 1}"))
        if problem.q[i] != 0:
            row.append((-1.0, f"q{i + 1}"))
        row += [(G[r, i], f"z{r + 1}") for r in range(6) if g_used[r, i]]
        terms[f"x{i + 1}"] = row
    for k in range(n_g):
        terms[f"y{k + 1}"] = [(-1.0, f"v{k + 1}")]
    for r in range(6):
        row = [(-G[r, j], f"x{j + 1}") for j in range(3 * m) if g_used[r, j]]
        row.append((-1.0, f"f{r + 1}"))
        terms[f"z{r + 1}"] = row
    return terms


def driving_node(weight: float, source: str) -> str:
    """The node an integrator input resistor hangs from: the signal itself for c < 0, its
    inverse '<letter>n<index>' for c > 0. x and z get unity inverters; p, q, f and the clamp
    nodes v only have c < 0."""
    return f"{source[0]}n{source[1:]}" if weight > 0 else source


@dataclass
class Design:
    """The Fig. 1 circuit with components for one problem (see the module docstring).

    ``problem`` is what the circuit computes: the grasp with mu reduced by the friction margin;
    ``grasp`` is the grasp as given, against whose mu the forces are judged (Coulomb)."""

    problem: GraspProblem
    scaling: Scaling  # resolved: volts_per_newton and capacitor are numbers
    capacitor: float  # F, every integrator
    r0: float  # ohms, the unit resistor: lam = 1 / (r0 C)
    resistors: list[Resistor]
    inverted: list[str]  # nodes that get a unity inverter (their inverse is '<letter>n<index>')
    series: str
    multipliers_per_contact: int
    grasp: GraspProblem
    dropped: list[tuple[str, str, float]] = field(default_factory=list)  # (integrator, source, weight)
    notes: list[str] = field(default_factory=list)
    rail_report: RailReport | None = None  # the automatic design's rail check under the problem's load
    # the improved network's change of variables (circuit.preconditioning), None for the paper's weights
    network: NetworkDesign | None = None

    @property
    def network_name(self) -> str:
        return "paper" if self.network is None else self.network.network

    def forces(self, x) -> np.ndarray:
        """The circuit's x outputs (..., 3m) in newtons: x = S x~ for the improved network (the
        per-contact units are the output scaling of the ADC side), as they are for the paper's."""
        x = np.array(x, dtype=float)  # a copy: callers keep it while the states move on
        return x if self.network is None else self.network.preconditioner.forces(x)

    def load_map(self) -> np.ndarray:
        """The 6 x 6 matrix from a physical load f_ext (N, N m) to the circuit's load inputs (the
        DAC side): torques in N per length unit, then the whitening L^-1 of the improved network."""
        unit = length_unit(self.grasp)
        to_units = np.diag([1.0, 1.0, 1.0, 1.0 / unit, 1.0 / unit, 1.0 / unit])
        if self.network is None:
            return to_units
        return np.linalg.solve(self.network.preconditioner.whitening, to_units)

    @cached_property
    def optimum_state(self) -> np.ndarray:
        """The optimum of the circuit's problem (x, y, z), against which its circuits are judged
        (a check only): the reference solver's, for the cone on the smoothed cone the circuit
        computes (``idle_smoothing`` widens it into a margin: about 1 % of the forces, no longer
        the rounding error by which the exact cone's optimum would differ)."""
        from circuit.reference import ReferenceSolverError, reference_solve

        try:
            solution = reference_solve(self.problem, smoothed_cone=True)
        except ReferenceSolverError as err:  # e.g. 'almost solved' on a grasp near the edge of holding
            raise ProblemError(
                f"the circuit's problem has no reliable optimum to scale the circuit by and judge it against "
                f"({err}); another --friction-margin or --friction model changes that problem"
            ) from None
        if solution.x is None:
            raise ProblemError(
                f"the grasp problem is {solution.status}: there is no optimum to compare the circuit with"
            )
        return solution.state

    def optimum_forces(self) -> np.ndarray:
        """The optimum of the circuit's problem (``optimum_state``) in newtons."""
        return self.forces(self.optimum_state[: 3 * self.problem.m])

    @property
    def volts_per_newton(self) -> float:
        return float(self.scaling.volts_per_newton)  # type: ignore[arg-type]

    @property
    def volts_per_multiplier(self) -> float:
        """Volts per unit of y (a numerically unless set)."""
        b = self.scaling.volts_per_multiplier
        return self.volts_per_newton if b is None else b

    def resistor_values(self, rounded: bool) -> np.ndarray:
        return np.array([r.rounded if rounded else r.ohms for r in self.resistors])

    @property
    def opamp_count(self) -> int:
        """Op-amp stages: one integrator per state, the unity inverters, one clamp per constraint
        (in this order wherever parts are listed per op-amp)."""
        return self.problem.state_size + len(self.inverted) + self.problem.n_g

    def state_scale(self) -> np.ndarray:
        """Volts per unit of each state (a for x and z, b for y), in the order of u."""
        p = self.problem
        a, b = self.volts_per_newton, self.volts_per_multiplier
        return np.concatenate([np.full(3 * p.m, a), np.full(p.n_g, b), np.full(6, a)])


def peak_estimate(problem: GraspProblem) -> float:
    """An estimate, from the grasp's geometry and its load envelope alone, of the largest state a
    circuit reaches (in N, or N per length for z's torque rows): the friction-free multipliers
    z0 = -(G G')^-1 f_ext and forces x0 = G' z0 bounded over the envelope, times 1 + 1/mu_min
    (friction makes normal forces carry tangential ones)."""
    env = problem.design_envelope
    G = problem.G
    M = np.linalg.pinv(G @ G.T)
    z_bound = np.linalg.norm(M[:, :3], axis=1) * env.max_force + np.linalg.norm(M[:, 3:], axis=1) * env.max_torque
    x_bound = np.abs(G.T) @ z_bound
    friction = 1.0 + 1.0 / float(problem.mu.min())
    return max(friction * z_bound.max(), friction * x_bound.max(), env.max_force, env.max_torque)


def automatic_volts_per_newton(problem: GraspProblem, rail: float, network: NetworkDesign | None = None) -> float:
    """The largest 'round' V/N (1, 2, 5 per decade, rounded down) that keeps PEAK_SAFETY times
    the peak estimate within HEADROOM of the rails: as large as fits, so that offsets matter least.
    The paper's weights take ``peak_estimate``; the improved network its design's bounds on x~ and
    g~ over the whole envelope and its largest load input, which bound the optimum's signals and so
    need no safety factor (its bounds on y~ and z~ are loose by orders of magnitude: the rail
    check measures those, and the transients)."""
    if network is None:
        peak = PEAK_SAFETY * peak_estimate(problem)
    else:  # bounds, not an estimate: no safety factor (the rail check lowers a for a transient)
        peak = improved_peak_estimate(network, problem.design_envelope)
    return _round_down(HEADROOM * rail / peak)


def improved_peak_estimate(network: NetworkDesign, envelope: LoadEnvelope) -> float:
    """The improved network's largest x~ and g~ at an optimum of any envelope load (its
    ``signal_bound``) and its largest load input L^-1 f over the envelope's vertices."""
    x_max, _, _, g_max = network.signal_bound
    return max(x_max, g_max, load_input_bound(network, envelope))


def load_input_bound(network: NetworkDesign, envelope: LoadEnvelope) -> float:
    """The largest |L^-1 f| component over the vertices of a polytope containing the envelope."""
    return float(np.abs(network.preconditioner.wrench(envelope_vertices(envelope))).max())


def _weight_magnitudes(problem: GraspProblem) -> np.ndarray:
    return np.array([abs(c) for terms in integrator_inputs(problem).values() for c, _ in terms])


def _choose_capacitor(scaling: Scaling, problem: GraspProblem) -> float:
    """The E12 capacitor putting R0 = 1/(lam C) nearest R0_TARGET while every kept weight's
    resistor R0/|c| stays within R_MIN..R_MAX (or the designer's C, checked)."""
    if scaling.capacitor is not None:
        c = scaling.capacitor
        if not C_MIN <= c <= C_MAX:
            raise ProblemError(f"capacitor: {c:g} F is outside the practical range {C_MIN:g}..{C_MAX:g} F")
        return c
    weights = _weight_magnitudes(problem)
    largest = weights.max()
    kept = weights[weights >= DROP_RATIO * largest]
    low, high = R_MIN * largest, R_MAX * kept.min()  # the R0 that fit every kept weight
    candidates = [v * 10.0**e for e in range(-10, -4) for v in E12]
    candidates = [c for c in candidates if C_MIN <= c <= C_MAX]
    fitting = [c for c in candidates if low <= 1.0 / (scaling.lam * c) <= high]
    pool = fitting or candidates
    return min(pool, key=lambda c: abs(math.log(1.0 / (scaling.lam * c) / R0_TARGET)))


def length_unit(problem: GraspProblem) -> float:
    """The circuit's length unit: the power of ten nearest the grasp's size (m)."""
    return 10.0 ** round(math.log10(problem.length_scale))


def circuit_problem_of(problem: GraspProblem, margin: float, friction=None) -> GraspProblem:
    """What the circuit computes: the grasp with every mu reduced by the share ``margin``, its
    friction model ``friction`` (default the grasp's) and its lengths in ``length_unit`` (torques
    in N per unit). Measuring lengths in a unit near the
    grasp's size divides G's torque rows and the load's torques by the same number, which leaves
    the optimal forces as they are but keeps every weight near 1 (a 5 cm grasp in metres has
    lever arms of 0.05, so resistors 20 times R0 and a loop 400 times slower)."""
    unit = length_unit(problem)
    contacts = tuple(replace(c, mu=c.mu * (1.0 - margin), position=c.position / unit) for c in problem.contacts)
    wrench = np.concatenate([problem.wrench[:3], problem.wrench[3:] / unit])
    envelope = problem.envelope
    if envelope is not None:
        envelope = LoadEnvelope(envelope.max_force, envelope.max_torque / unit)
    return GraspProblem(contacts, wrench, friction or problem.friction, problem.Q, problem.q, envelope)


def holdable(problem: GraspProblem) -> bool:
    """Whether some contact forces within the friction model balance the load (a check by the
    reference solver, on the smoothed cone for the cone: it sets nothing). A grasp at the very edge
    of holding, where Clarabel ends 'almost solved' and cannot tell, counts as not holdable."""
    from circuit.reference import ReferenceSolverError, reference_solve

    try:
        return reference_solve(problem, smoothed_cone=True).status == "optimal"
    except ReferenceSolverError:
        return False


class CannotHold(ProblemError):
    """The grasp cannot resist its load: an answer about the grasp, not bad input (exit 1 in the CLI)."""


def check_holdable(problem: GraspProblem) -> None:
    """Refuse a grasp whose contacts cannot resist its load under its friction model."""
    if not holdable(problem):
        raise CannotHold(
            f"problem: this grasp cannot hold the load (no contact forces within the {problem.friction.name} "
            f"friction model balance f_ext = {np.round(problem.wrench, 6).tolist()}); no choice of components "
            f"changes that: add contacts, move them, or reduce the load"
        )


def design(
    problem: GraspProblem,
    scaling: Scaling | None = None,
    series: str = "E96",
    strict: bool = True,
    network: str = "auto",
) -> Design:
    """Every component of the op-amp circuit for ``problem``; refuses impossible choices.

    ``network`` 'improved' builds the improved network of docs/float_model.md (the same circuit
    with other weights, ``circuit.preconditioning.design``) where its envelope setup exists, else
    the paper's weights with a note saying why; 'paper' builds the paper's weights; 'auto' (the
    default) is 'paper' for the paraboloid and 'improved' else (HARDWARE_NETWORKS).

    Volts per newton and C are chosen for the grasp and its load envelope unless ``scaling`` sets
    them; an automatic volts per newton is then checked by ``rail_check`` (the float circuit from
    zero under the problem's load) and lowered to the E12 value below the largest that fits when
    a node would leave the rails: ``peak_estimate`` bounds the forces, not the paraboloid's y,
    which can be 50 times larger. A weight below DROP_RATIO of the circuit's largest gets no resistor (listed in
    ``dropped``). A weight whose resistor R0 / |c| still falls outside R_MIN..R_MAX (a designer's
    C) is refused when ``strict``; with ``strict=False`` it is kept and listed in ``notes`` (the
    behavioural netlist, which has no resistors, does not care).

    A cone's smoothing is widened to the g processors' offset (``idle_smoothing``) where the
    problem's is narrower, so that a contact the optimum leaves idle stays inside Coulomb's cone."""
    if not isinstance(problem, GraspProblem):
        raise ProblemError(f"problem: expected a GraspProblem, got {type(problem).__name__}")
    scaling = (scaling or Scaling()).checked()
    check_hardware_network(network)
    if series not in E_SERIES:
        raise ProblemError(f"series: expected one of {', '.join(E_SERIES)}, got {series!r}")
    d = _railed_design(problem, scaling, series, strict, network, problem.friction)
    for _ in range(IDLE_SMOOTHING_TRIES):
        widening = idle_smoothing(d)
        if widening is None:
            return d
        d = _railed_design(problem, scaling, series, strict, network, widening.cone)
        d.notes.append(_smoothing_note(d, widening.limit))
    return d


def _smoothing_note(d: Design, limit: str) -> str:
    eps, offset = smoothing_newtons(d), offset_newtons(d)
    if eps >= offset * (1 - SMOOTHING_SLACK):
        why = (
            "the largest offset of a g processor (multiplier and clamp) in force units, so that an idle "
            "contact's force stays inside Coulomb's cone"
        )
    else:  # what held the widening (``Widening.limit``); 'offset': the volts per newton then moved
        cause = {
            "offset": "the widest the design reached (its volts per newton change with it)",
            "cap": f"{SMOOTHING_CAP:.0%} of the force scale",
            "room": "the widest with which the grasp keeps room to hold its load",
        }[limit]
        why = f"{cause}: the g processors' offset stands for more ({offset:.3g} N), so an idle contact may slip"
    return f"cone smoothing: eps = {eps:.3g} N, {why}; every contact presses with at least 2 eps / mu"


def _railed_design(problem, scaling: Scaling, series: str, strict: bool, network: str, friction) -> Design:
    """``design`` for the circuit's friction model ``friction``, its volts per newton lowered to fit
    the rails where it is automatic."""
    circuit = _circuit_of(problem, scaling, network, friction)
    d = _design(problem, circuit, circuit.scaling, series, strict)
    if scaling.volts_per_newton is not None or scaling.volts_per_multiplier is not None:
        return d
    d.rail_report = report = rail_check(d)
    if report.ok:
        return d
    fitting = _round_down(report.best_volts_per_newton, E12)  # measured: fits closer than the estimate's steps
    lowered = _design(problem, circuit, replace(circuit.scaling, volts_per_newton=fitting), series, strict)
    lowered.rail_report = report.rescaled(fitting)
    lowered.notes.append(
        f"volts per newton: {d.volts_per_newton:g} V/N (from the load envelope) would put nodes near the rails "
        f"(peak {max(report.peaks.values()):.3g} V), so the design uses {fitting:g} V/N"
    )
    return lowered


IDLE_SMOOTHING_TRIES = 3  # the widened smoothing can change the volts per unit it depends on: check again
SMOOTHING_SLACK = 0.01  # a smoothing this near the offsets covers them (the last widening moved the unit a little)
# A contact with less force than this share of the force scale carries nothing (idle).
IDLE_SHARE = 0.02
# The cone's smoothing is widened up to this share of the force scale and no further: a design whose
# g offsets stand for more (a volt standing for far more force than the grasp needs) would move
# every loaded contact by more, and its network slows (10 %: up to 30 times, docs/hardware.md).
SMOOTHING_CAP = 0.05
# A widened smoothing leaves the grasp room to hold its load: it would still hold with ROOM times it
# (real grasp #38 holds up to 3.2 % of its force scale and its offsets need 3.1 %), tried in steps of SHRINK
ROOM, SHRINK = 1.5, 0.8


@dataclass(frozen=True)
class Widening:
    """A wider smoothing for a cone design and what held it: 'offset' (none: it covers the g
    offsets), 'cap' (SMOOTHING_CAP) or 'room' (narrowed so that the grasp keeps room to hold)."""

    cone: Cone
    limit: str


def idle_smoothing(d: Design) -> Widening | None:
    """For a cone design, the wider smoothing its g processors' offsets need, or None if its own
    is wide enough (or the model is not a cone).

    At a contact the optimum leaves idle the force sits at the cone's tip, where the 10 % friction
    margin is 10 % of nothing: a g processor whose output is off by delta lets the clamp settle
    the constraint at g = -delta, i.e. |t| up to mu' n + delta, out of Coulomb's cone for a normal
    force below about delta / (0.1 mu) (measured on the paper's example: the idle finger holds
    2 - 4 % of the load at 1.01 - 1.16 times its friction limit in one Monte Carlo circuit in 14).
    The smoothed cone g = sqrt(|t|^2 + eps^2) + eps - mu n keeps every force it accepts at least
    eps inside the cone, so eps = delta_max covers it. delta_max is the trimmed multiplier offset
    plus the clamp op-amp's input offset (the parts' figures, ``parts``), volts at the g node,
    i.e. delta_max / b network units, times the force each unit stands for at a contact
    (``offset_newtons``), up to SMOOTHING_CAP of the force scale.

    Every contact must then press with at least 2 eps / mu, which thins the forces that hold the
    load; eps shrinks by SHRINK until the grasp would still hold with ROOM times it, so that the
    network keeps room to settle (a grasp that needs nearly all its friction cannot take a wide
    smoothing)."""
    cone = d.problem.friction
    if not isinstance(cone, Cone):
        return None
    have = smoothing_newtons(d) / d.grasp.force_scale  # shares of the force scale
    offsets = offset_newtons(d) / d.grasp.force_scale  # shares of the force scale
    needed, limit = (offsets, "offset") if offsets <= SMOOTHING_CAP else (SMOOTHING_CAP, "cap")
    while needed > have and not holdable(circuit_problem_of(d.grasp, d.scaling.friction_margin, Cone(ROOM * needed))):
        needed, limit = needed * SHRINK, "room"
    if have >= needed * (1 - 1e-9):
        return None
    return Widening(Cone(needed), limit)


def smoothing_newtons(d: Design) -> float:
    """A cone design's smoothing eps in newtons (the circuit's problem has it in network units)."""
    cone = d.problem.friction
    if not isinstance(cone, Cone):
        raise ProblemError(f"friction: the {cone.name} model has no smoothing (only the cone has)")
    return cone.smoothing * d.problem.force_scale * _newtons_per_unit(d)


def offset_newtons(d: Design) -> float:
    """The largest offset of a g processor's output (trimmed multiplier plus clamp op-amp, volts
    at the g node, b volts per network unit) in newtons."""
    from circuit.hardware import parts as catalogue

    volts = catalogue.AD633.offset_trimmed + catalogue.OPA4192.offset_max
    return volts / d.volts_per_multiplier * _newtons_per_unit(d)


def _newtons_per_unit(d: Design) -> float:
    return 1.0 if d.network is None else float(np.max(d.network.preconditioner.contact_scale))


ROUND_STEPS = (1.0, 2.0, 5.0)  # an estimated volts per newton is rounded down to one of these per decade


def _round_down(value: float, steps=ROUND_STEPS) -> float:
    """The largest of ``steps`` times a power of ten that is at most ``value``."""
    decade = 10.0 ** math.floor(math.log10(value))
    largest = max(step * decade for step in steps if step * decade <= value * (1 + 1e-12))
    return float(f"{largest:.6g}")  # 0.15, not 1.5 * 0.1 = 0.15000000000000002


# What ``design`` builds by default: 'auto' is the improved network for the pyramid and the cone and
# the paper's weights for the paraboloid. In continuous time (one RC for every integrator) the improved
# paraboloid network settled slower than the paper's on every seeded real grasp where its setup exists
# (docs/hardware.md, "Which network"); on the pyramid it settles faster.
HARDWARE_NETWORKS = ("auto", "improved", "paper")


def check_hardware_network(network: str) -> str:
    if network not in HARDWARE_NETWORKS:
        raise ProblemError(f"network: expected one of {', '.join(HARDWARE_NETWORKS)}, got {network!r}")
    return network


def built_network(circuit_problem: GraspProblem, network: str) -> tuple[NetworkDesign | None, str | None]:
    """The improved network's design for the circuit's problem, or (None, why) when it is refused
    (or not asked for): the circuit then takes the paper's weights."""
    if network == "paper" or (network == "auto" and circuit_problem.friction.name == "paraboloid"):
        return None, None
    try:
        bounds = envelope_bounds(circuit_problem, solve_vertices=True)
        return network_design(circuit_problem, "improved", bounds=bounds), None
    except ValueError as err:  # the envelope's bounds could not be built (the message names the field)
        return None, f"network: the paper's weights (the improved network's setup was refused: {err})"


@dataclass
class _Circuit:
    """What a design's circuit computes, before its parts: the problem (the improved network's
    equivalent one where it is built), the envelope it must hold, the network's design, the
    scaling with the friction margin used, and the notes so far."""

    problem: GraspProblem
    envelope: LoadEnvelope
    network: NetworkDesign | None
    scaling: Scaling
    notes: list[str]


def _circuit_of(problem: GraspProblem, scaling: Scaling, network: str, friction) -> _Circuit:
    """The circuit's problem for the friction model ``friction``: the grasp with the friction
    margin (halved while it leaves no forces that hold the load) and the network ``network``."""
    check_holdable(problem)
    notes: list[str] = []
    margin = scaling.friction_margin
    circuit_problem = circuit_problem_of(problem, margin, friction)
    while margin > MARGIN_FLOOR and not holdable(circuit_problem):  # the grasp needs nearly its full mu
        margin = margin / 2
        circuit_problem = circuit_problem_of(problem, margin, friction)
    if margin != scaling.friction_margin:
        if margin <= MARGIN_FLOOR:
            margin = 0.0
            circuit_problem = circuit_problem_of(problem, margin, friction)
        notes.append(
            f"friction margin: {scaling.friction_margin:.0%} leaves no forces that hold the load, so the design uses "
            f"{margin:.2%}: this grasp needs nearly all its friction, so the built circuit may slip and its "
            "network settle slowly (the forces that hold the load are few)"
        )
        scaling = replace(scaling, friction_margin=margin)
    made, refused = built_network(circuit_problem, network)
    if refused:
        notes.append(refused)
    envelope = circuit_problem.design_envelope
    if made is not None:  # the same circuit with the improved network's weights
        circuit_problem = made.problem
    return _Circuit(circuit_problem, envelope, made, scaling, notes)


def _design(problem: GraspProblem, circuit: _Circuit, scaling: Scaling, series: str, strict: bool) -> Design:
    """``design`` of the circuit ``circuit`` with the volts per newton from the load envelope (or
    ``scaling``'s)."""
    notes = list(circuit.notes)
    circuit_problem, envelope, made = circuit.problem, circuit.envelope, circuit.network
    if scaling.volts_per_newton is None:
        scaling = replace(scaling, volts_per_newton=automatic_volts_per_newton(circuit_problem, scaling.rail, made))
    capacitor = _choose_capacitor(scaling, circuit_problem)
    scaling = replace(scaling, capacitor=capacitor)
    r0 = 1.0 / (scaling.lam * capacitor)
    if not R_MIN <= r0 <= R_MAX:
        raise ProblemError(
            f"lam: {scaling.lam:g} 1/s with C = {capacitor:g} F needs R0 = {r0:.4g} ohm, outside "
            f"{R_MIN:g}..{R_MAX:g} ohm; choose another capacitor or lam"
        )
    a = float(scaling.volts_per_newton)  # type: ignore[arg-type]
    largest_load = envelope.max_force if made is None else load_input_bound(made, envelope)
    load = a * max(np.abs(circuit_problem.wrench).max(), largest_load)
    if load >= scaling.rail:
        raise ProblemError(
            f"volts_per_newton: the load alone needs {load:.3g} V (|f_ext| at {a:g} V/N) but the rails are "
            f"+-{scaling.rail:g} V; leave volts_per_newton to be chosen, or give at most "
            f"{scaling.rail / (load / a):.3g}"
        )
    resistors: list[Resistor] = []
    inverted: list[str] = []
    dropped: list[tuple[str, str, float]] = []
    drop_below = DROP_RATIO * _weight_magnitudes(circuit_problem).max()

    def add(amp: Amplifier, role: str, source: str, weight: float, ohms: float, signal: str | None = None) -> None:
        if not R_MIN <= ohms <= R_MAX:
            message = (
                f"weights: {amp} from {source} (weight {weight:.4g}) needs {ohms:.4g} ohm, outside "
                f"{R_MIN:g}..{R_MAX:g} ohm with C = {capacitor:g} F (R0 = {r0:.4g} ohm); leave the capacitor "
                f"to be chosen"
            )
            if strict:
                raise ProblemError(message)
            notes.append(message)
        resistors.append(
            Resistor(
                f"R{len(resistors) + 1}",
                amp,
                role,
                source,
                signal or source,
                float(weight),
                float(ohms),
                e_series_round(ohms, series),
            )
        )

    for node, terms in integrator_inputs(circuit_problem).items():
        for weight, source in terms:
            if abs(weight) < drop_below:
                dropped.append((node, source, float(weight)))
                continue
            drive = driving_node(weight, source)
            if drive != source and source[0] in "xz" and source not in inverted:
                inverted.append(source)
            add(Amplifier("int", node), "in", drive, weight, r0 / abs(weight), source)
    inverted.sort(key=lambda s: (s[0], int(s[1:])))
    for node in inverted:
        add(Amplifier("inv", node), "in", node, -1.0, r0)
        add(Amplifier("inv", node), "fb", f"{node[0]}n{node[1:]}", -1.0, r0)
    rs = max(CLAMP_SHARE * r0, R_MIN)
    for k in range(circuit_problem.n_g):  # Rs from Y to the clamp node (module docstring)
        add(Amplifier("clamp", f"y{k + 1}"), "in", f"y{k + 1}", -r0 / rs, rs)
    if dropped:
        notes.append(
            f"dropped {len(dropped)} weights below {DROP_RATIO:g} of the largest ({drop_below:.3g}; the "
            f"largest dropped {max(abs(w) for _, _, w in dropped):.3g}): no resistor realises them"
        )
    per_contact = {"paraboloid": 4, "cone": 5}.get(circuit_problem.friction.name, 0)
    return Design(
        circuit_problem,
        scaling,
        capacitor,
        r0,
        resistors,
        inverted,
        series,
        per_contact,
        problem,
        dropped,
        notes,
        network=made,
    )


# --- the op-amp circuit as non-ideal Fig. 1 blocks ----------------------------------------------
@dataclass
class Parts:
    """Actual values of the parts, each a number or an array with a leading batch axis B.

    resistors          ohms, (n_resistors,) or (B, n_resistors), in ``Design.resistors`` order
    capacitors         farads per integrator, (n_states,) or (B, n_states)
    opamp_gain         DC open-loop gain A: a number (or (B,)) for every op-amp, or one per op-amp
                       (n_opamps,) or (B, n_opamps) in ``Design.opamp_count`` order; inf = ideal
    offset_integrator  input offset voltage of each integrator's op-amp (V), (n_states,) or batched
    offset_inverter    input offset of each inverter (V), (n_inverters,) or batched
    offset_clamp       input offset of each y clamp's op-amp (V), (n_g,) or batched
    multiplier_gain    relative gain error of the g and grad_g processors, (m*k + 3m,) or batched
    multiplier_offset  output offset of the processors (V), same shape
    diode_leakage      reverse current of each y clamp's diode into its clamp node (A), a number or
                       (n_g,) or batched: an inactive multiplier rests at Y = -I Rs instead of 0
    """

    resistors: np.ndarray
    capacitors: np.ndarray
    opamp_gain: object = np.inf
    offset_integrator: object = 0.0
    offset_inverter: object = 0.0
    offset_clamp: object = 0.0
    multiplier_gain: object = 0.0
    multiplier_offset: object = 0.0
    diode_leakage: object = 0.0

    def batch_of_one(self) -> Parts:
        """These parts (of one circuit, no batch axis) as a batch of one circuit."""
        return Parts(
            **{name: np.asarray(value)[None] if np.ndim(value) else value for name, value in vars(self).items()}
        )


def nominal_parts(d: Design, rounded: bool = False, opamp_gain=np.inf) -> Parts:
    n_states = d.problem.state_size
    return Parts(d.resistor_values(rounded), np.full(n_states, d.capacitor), opamp_gain)


def _amp_factor(noise_gain, gain):
    """Closed-loop factor 1 / (1 + NG / A) of an inverting stage (1 for an ideal op-amp)."""
    return 1.0 / (1.0 + noise_gain / gain)


def opamp_nonideal(d: Design, parts: Parts, rails: bool = False) -> dict[str, NonIdeal]:
    """The op-amp circuit built from ``parts``, as NonIdeal parameters of its blocks (force units;
    derivation in the module docstring): Fig. 1's blocks, but for the y stage, which is 'clamp' in
    place of sum_y and the limiter (``circuit.hardware.built_circuit`` reads it: the y rate is
    max(g block's output, clamp gain * -y + clamp offset)). With exact parts, infinite gain and no
    offsets every field is zero but the clamp's gain error k - 1 (k = R0 / (R0 + Rs)), which moves
    no equilibrium. ``rails`` adds the op-amps' output swing +-rail (volts, in each block's units)
    to the integrators, the processors and the clamp."""
    p = d.problem
    n_x, n_g = 3 * p.m, p.n_g
    R = np.asarray(parts.resistors, dtype=float)
    batch = R.shape[:-1]
    A = np.asarray(parts.opamp_gain, dtype=float)  # 1 / inf = 0 makes every formula ideal
    per_opamp = A.ndim == R.ndim  # one gain per op-amp: integrators, inverters, clamps in turn
    n = p.state_size

    def gain_of(opamp: int):
        return A[..., opamp] if per_opamp else A

    a, b, r0 = d.volts_per_newton, d.volts_per_multiplier, d.r0
    ratio = r0 / R  # |c| as built, per resistor

    def element(values, i):
        values = np.asarray(values, dtype=float)
        return values[..., i] if values.ndim else values

    by_amp: dict[Amplifier, list[int]] = {}
    for i, r in enumerate(d.resistors):
        by_amp.setdefault(r.amp, []).append(i)
    inverter_gain, inverter_offset = {}, {}  # an inverter gives -k s + e
    for i, node in enumerate(d.inverted):
        rin, rfb = (R[..., j] for j in by_amp[Amplifier("inv", node)])
        noise_gain = 1.0 + rfb / rin
        factor = _amp_factor(noise_gain, gain_of(n + i))
        inverter_gain[node] = rfb / rin * factor
        inverter_offset[node] = noise_gain * element(parts.offset_inverter, i) * factor
    weights = {"Q": np.zeros(batch + (n_x, n_x)), "G_T": np.zeros(batch + (n_x, 6)), "G": np.zeros(batch + (6, n_x))}
    gains = {
        "p": np.ones(batch + (n_x,)),
        "q": np.ones(batch + (n_x,)),
        "f": np.ones(batch + (6,)),
    }
    gain_error, leakage, offset = (np.zeros(batch + (n,)) for _ in range(3))
    for s, node in enumerate(state_nodes(p)):
        inputs = by_amp[Amplifier("int", node)]
        conductance_ratio = sum(ratio[..., i] for i in inputs)  # R0 * sum of input conductances
        drift = conductance_ratio * element(parts.offset_integrator, s)
        own = np.ones(batch)  # int_y's weight on its clamp node, which sets its loop gain
        for i in inputs:
            r = d.resistors[i]
            if r.source == r.signal:
                effective = -ratio[..., i]
            else:  # through an inverter: + (R0/R) k s, less its offset
                effective = ratio[..., i] * inverter_gain[r.signal]
                drift = drift - ratio[..., i] * inverter_offset[r.signal]
            kind, j = r.signal[0], int(r.signal[1:]) - 1
            if node[0] == "x" and kind == "x":
                weights["Q"][..., s, j] = -effective
            elif node[0] == "x" and kind == "z":
                weights["G_T"][..., s, j] = effective
            elif node[0] == "z" and kind == "x":
                weights["G"][..., s - n_x - n_g, j] = -effective
            elif kind == "v":
                own = ratio[..., i]
            else:
                gains[kind][..., j] = ratio[..., i]
        gain_error[..., s] = (
            d.capacitor / np.asarray(parts.capacitors, dtype=float)[..., s] / (1.0 + 1.0 / gain_of(s)) * own - 1.0
        )
        leakage[..., s] = conductance_ratio / (gain_of(s) * own)
        offset[..., s] = drift / (own * (b if node[0] == "y" else a))
    # the y clamps, in units of -v / b: max(g - (g offset + clamp Vos) / b, -k y - ((1 - k) Vos_int + I Rs k) / b)
    # (the clamp's finite gain leaves v within 1/A of its 12 V swing, ~10 uV, of gn + Vos: not modelled)
    divider, clamp_offset = np.ones(batch + (n_g,)), np.zeros(batch + (n_g,))
    clamp_vos = np.zeros(batch + (n_g,))
    for k in range(n_g):
        rs = R[..., by_amp[Amplifier("clamp", f"y{k + 1}")][0]]
        r_in = R[..., by_amp[Amplifier("int", f"y{k + 1}")][0]]
        divider[..., k] = r_in / (r_in + rs)
        # the diode's reverse current I into v adds I (Rs || R0) = I Rs k to v on the inactive branch
        leak = element(parts.diode_leakage, k) * rs * divider[..., k]
        clamp_offset[..., k] = -((1.0 - divider[..., k]) * element(parts.offset_integrator, n_x + k) + leak) / b
        clamp_vos[..., k] = element(parts.offset_clamp, k)
    mult_gain = np.asarray(parts.multiplier_gain, dtype=float)
    mult_offset = np.asarray(parts.multiplier_offset, dtype=float)

    def split(values):
        return (values[..., :n_g], values[..., n_g:]) if values.ndim else (values, values)

    g_mult, grad_mult = split(mult_gain)
    g_off, grad_off = split(mult_offset)

    def relative(effective, designed):
        nonzero = designed != 0
        return np.where(nonzero, effective / np.where(nonzero, designed, 1.0) - 1.0, 0.0)

    x_part, y_part, z_part = slice(0, n_x), slice(n_x, n_x + n_g), slice(n_x + n_g, n)
    swing = d.scaling.rail if rails else np.inf

    def within(scale):  # the rails in the block's units
        return {"rail_low": -swing / scale, "rail_high": swing / scale}

    return {
        "int_x": NonIdeal(gain_error[..., x_part], offset[..., x_part], leakage[..., x_part], **within(a)),
        "int_y": NonIdeal(gain_error[..., y_part], offset[..., y_part], leakage[..., y_part], **within(b)),
        "int_z": NonIdeal(gain_error[..., z_part], offset[..., z_part], leakage[..., z_part], **within(a)),
        "Q": NonIdeal(gain_error=relative(weights["Q"], p.Q)),
        "G": NonIdeal(gain_error=relative(weights["G"], p.G)),
        "G_T": NonIdeal(gain_error=relative(weights["G_T"], p.G.T)),
        "grad_g": NonIdeal(
            gain_error=gains["p"] * (1.0 + grad_mult) - 1.0, offset=gains["p"] * grad_off / a, **within(a)
        ),
        "g": NonIdeal(gain_error=g_mult, offset=-(g_off + clamp_vos) / b, **within(b)),
        "q": NonIdeal(gain_error=gains["q"] - 1.0),
        "f_ext": NonIdeal(gain_error=gains["f"] - 1.0),
        "clamp": NonIdeal(gain_error=divider - 1.0, offset=clamp_offset, **within(b)),
    }


# --- processors' scale factors ----------------------------------------------------------------
@dataclass(frozen=True)
class ScaleFactor:
    """One gain inside a processor: ``output`` = ``gain`` * ``input`` (volts to volts)."""

    processor: str
    output: str
    input: str
    gain: float

    def __post_init__(self):
        object.__setattr__(self, "gain", float(self.gain))


def processor_scales(d: Design) -> list[ScaleFactor]:
    """The gains the g and grad_g processors apply (paraboloid and cone: around the multipliers
    X Y / Vm; pyramid: resistor weights), per contact, from the scaling of the module docstring;
    the g processors give gn = -b g, the clamps' reference."""
    p = d.problem
    a, b, vm = d.volts_per_newton, d.volts_per_multiplier, d.scaling.multiplier_scale
    scales = []
    for i in range(p.m):
        x1, x2, x3, y = (f"x{3 * i + 1}", f"x{3 * i + 2}", f"x{3 * i + 3}", f"y{i + 1}")
        mu = p.mu[i]
        if p.friction.name == "paraboloid":
            scales += [
                ScaleFactor(f"g{i + 1}", f"gn{i + 1}", f"({x1}^2 + {x2}^2)/Vm", -b * vm / a**2),
                ScaleFactor(f"g{i + 1}", f"gn{i + 1}", x3, mu * b / a),
                ScaleFactor(f"grad_g{i + 1}", f"p{3 * i + 1}", f"{x1} {y}/Vm", 2 * vm / b),
                ScaleFactor(f"grad_g{i + 1}", f"p{3 * i + 2}", f"{x2} {y}/Vm", 2 * vm / b),
                ScaleFactor(f"grad_g{i + 1}", f"p{3 * i + 3}", y, -mu * a / b),
            ]
        elif p.friction.name == "cone":
            scales += [
                ScaleFactor(f"g{i + 1}", f"gn{i + 1}", f"sqrt({x1}^2 + {x2}^2 + (a eps)^2)", -b / a),
                ScaleFactor(f"g{i + 1}", f"gn{i + 1}", x3, mu * b / a),
                ScaleFactor(f"grad_g{i + 1}", f"p{3 * i + 1}", f"{x1} {y}/radius", a / b),
                ScaleFactor(f"grad_g{i + 1}", f"p{3 * i + 2}", f"{x2} {y}/radius", a / b),
                ScaleFactor(f"grad_g{i + 1}", f"p{3 * i + 3}", y, -mu * a / b),
            ]
        else:
            normals = p.constraints.grad(np.zeros((p.m, 3)))[i]
            k = p.friction.per_contact
            for j in range(k):
                for c in range(3):
                    scales.append(
                        ScaleFactor(
                            f"g{i * k + j + 1}", f"gn{i * k + j + 1}", f"x{3 * i + c + 1}", -b / a * normals[j, c]
                        )
                    )
                    scales.append(
                        ScaleFactor(f"grad_g{i + 1}", f"p{3 * i + c + 1}", f"y{i * k + j + 1}", a / b * normals[j, c])
                    )
    return scales


# --- rails --------------------------------------------------------------------------------------
HEADROOM = 0.8  # a node may use this share of the rail
RAIL_RTOL = 1e-6  # the rail check's integration tolerance


@dataclass
class RailReport:
    """Peak |voltage| of every node group over a trajectory, against the rails.

    peaks        {group: peak volts}; groups scale with a except 'multiplier products' (with a^2)
    ok           every peak is within HEADROOM * rail
    best_volts_per_newton   the largest a that keeps every node within HEADROOM * rail (b = a)
    """

    rail: float
    peaks: dict[str, float]
    ok: bool
    volts_per_newton: float
    best_volts_per_newton: float

    def rescaled(self, volts_per_newton: float) -> RailReport:
        """The same trajectory at another a (b = a): linear nodes scale with a, products with a^2."""
        k = volts_per_newton / self.volts_per_newton
        peaks = {name: v * (k * k if name == "multiplier products" else k) for name, v in self.peaks.items()}
        ok = all(v <= HEADROOM * self.rail for v in peaks.values())
        return RailReport(self.rail, peaks, ok, volts_per_newton, self.best_volts_per_newton)

    def text(self) -> str:
        lines = [f"rails +-{self.rail:g} V (use up to {HEADROOM:.0%}), scaling {self.volts_per_newton:g} V/N"]
        for name, peak in self.peaks.items():
            flag = "" if peak <= HEADROOM * self.rail else "   <-- too close to the rail"
            lines.append(f"  {name:<22} peak {peak:9.4f} V{flag}")
        verdict = "all nodes within the rails" if self.ok else "NODES LEAVE THE RAILS"
        lines.append(
            f"{verdict}; the largest scaling that fits is {self.best_volts_per_newton:.3g} V/N "
            f"(lower volts_per_newton to at most that if a node is flagged; raise it towards it to "
            f"make offsets matter less)"
        )
        return "\n".join(lines)


def rail_check(d: Design, wrench=None, t_end: float | None = None, samples: int = 2000) -> RailReport:
    """Simulate the float model from zero under ``wrench`` (None: the problem's; or a function of
    t in seconds, e.g. the paper's moving load) and compare every node's peak voltage with the
    rails. t_end defaults to 600 time constants. Under the problem's own load the peaks include
    the state the circuit must settle at (``Design.optimum_state``): on a slow network the
    multipliers are still growing towards it at t_end (measured: y 1.5 and z 1.1 times the rails at
    the optimum of pyramid:20 real grasp #0, y 27 times on a paraboloid grasp, where the circuit
    then rests on its rails, away from the optimum)."""
    from circuit.simulate import simulate

    p = d.problem
    lam = d.scaling.lam
    t_end = 600.0 / lam if t_end is None else float(t_end)
    t = np.linspace(0.0, t_end, samples)
    # peaks to a few digits: a loose tolerance (the default 1e-10 is for settled forces) is 10 times faster
    if wrench is not None:  # a physical load in time: the circuit's load inputs (``Design.load_map``)
        physical_wrench, to_inputs = wrench, d.load_map()
        wrench = lambda s: to_inputs @ physical_wrench(s)  # noqa: E731
    sol = simulate(p, (0.0, t_end), lam, wrench=wrench, t_eval=t, rtol=RAIL_RTOL, atol=RAIL_RTOL * p.force_scale)
    u = sol.y.T
    wrench_of_t = (lambda s: p.wrench) if wrench is None else wrench
    loads = np.array([wrench_of_t(s) for s in t])
    if wrench is None:
        u = np.vstack([u, d.optimum_state])
    x, y, z = u[:, : 3 * p.m], u[:, 3 * p.m : 3 * p.m + p.n_g], u[:, 3 * p.m + p.n_g :]
    signals = fig1_diagram(p, lam).compile().signals(u)  # the processors read x and y only, not the load
    g, grad_y = signals["g.out"], signals["grad_g.out"]
    a, b, vm = d.volts_per_newton, d.volts_per_multiplier, d.scaling.multiplier_scale
    linear = {
        "x integrators": a * np.abs(x).max(),
        "y integrators": b * np.abs(y).max(),
        "z integrators": a * np.abs(z).max(),
        "g processors": b * np.abs(g).max(),
        "grad_g processors": a * np.abs(grad_y).max(),
        "load sources": a * max(np.abs(loads).max(), np.abs(p.q).max()),
    }
    products = 0.0
    if p.friction.name in ("paraboloid", "cone"):
        xt = x.reshape(len(u), p.m, 3)[..., :2]
        products = max(a * a * np.abs(xt).max() ** 2 / vm, a * b * (np.abs(xt) * y[..., None]).max() / vm)
    peaks = dict(linear)
    peaks["multiplier products"] = products
    limit = HEADROOM * d.scaling.rail
    ok = all(v <= limit for v in peaks.values())
    # linear peaks scale with a, the products with a^2 (b = a when b is not set)
    per_volt = max(linear.values()) / a
    best = limit / per_volt
    if products > 0:
        best = min(best, a * math.sqrt(limit / products))
    return RailReport(d.scaling.rail, peaks, ok, a, best)


# --- bill of materials --------------------------------------------------------------------------
@dataclass(frozen=True)
class BomLine:
    category: str
    part: str  # manufacturer part number
    value: str
    tolerance: str
    quantity: int
    role: str
    maker: str = ""


def processor_resistors(d: Design) -> list[tuple[str, float, float]]:
    """The resistors of the g and grad_g processors' scaling stages: (role, gain, ohms). Each
    ``processor_scales`` gain is an inverting stage's Rf / Rin with Rin = R0 (unity gains need
    none beyond R0 itself); the pyramid's cos/sin facet weights are its resistor networks."""
    out = []
    for scale in processor_scales(d):
        gain = abs(scale.gain)
        if gain < DROP_RATIO:
            continue
        out.append((f"{scale.processor}: {scale.output} from {scale.input} (gain {scale.gain:.4g})", gain, d.r0 / gain))
    return out


def bill_of_materials(d: Design) -> list[BomLine]:
    """Every part of the op-amp circuit with its part number (circuit.hardware.parts): op-amps by
    stage and package, capacitors, every resistor value (weights, inverters, clamps and the
    processors' scaling resistors), multipliers, diodes, DACs, ADCs, reference, supply, decoupling."""
    from circuit.hardware import parts as catalogue

    p = d.problem
    m, n_g = p.m, p.n_g
    n_int = p.state_size
    opamp = catalogue.OPA4192
    processor_stages = {"paraboloid": 3, "cone": 3}.get(p.friction.name, 3 + p.friction.per_contact) * m
    stages = n_int + len(d.inverted) + n_g + processor_stages
    n_packages = catalogue.packages(stages, opamp.per_package)
    lines = [
        BomLine(
            "op-amp",
            opamp.part,
            f"GBW {opamp.gbw / 1e6:g} MHz, {opamp.slew / 1e6:g} V/us, Vos {opamp.offset_max * 1e6:g} uV max, RRIO",
            "-",
            n_packages,
            f"{stages} stages in {n_packages} quad packages: {n_int} integrators, {len(d.inverted)} inverters, "
            f"{n_g} y clamps, {processor_stages} processor stages",
            opamp.maker,
        ),
    ]
    cap = catalogue.capacitor_part(d.capacitor)
    lines.append(
        BomLine("capacitor", cap.part, _si(d.capacitor, "F"), "5%", n_int, "integrator, time constant R0 C", cap.maker)
    )
    tolerance = SERIES_TOLERANCE[d.series]
    part_tolerance = 0.01 if tolerance <= 0.02 else 0.05
    roles: dict[float, list[str]] = {}
    for r in d.resistors:
        roles.setdefault(r.rounded, []).append(f"{r.amp.kind}")
    for _role, _gain, ohms in processor_resistors(d):
        roles.setdefault(e_series_round(ohms, d.series), []).append("processor")
    roles.setdefault(e_series_round(d.r0, d.series), []).extend(["processor"] * processor_stages)  # feedback R0
    for value in sorted(roles):
        kinds = sorted(set(roles[value]))
        lines.append(
            BomLine(
                "resistor",
                catalogue.resistor_part(value, part_tolerance),
                _si(value, "ohm"),
                f"{part_tolerance:.0%}",
                len(roles[value]),
                f"{d.series}: " + ", ".join(ROLE_NAMES[k] for k in kinds),
                "Yageo",
            )
        )
    if d.multipliers_per_contact:
        mult = catalogue.AD633
        lines.append(
            BomLine(
                "multiplier",
                mult.part,
                f"XY/{mult.scale:g} V, {mult.bandwidth / 1e6:g} MHz",
                f"{mult.gain_error_max:.0%}",
                d.multipliers_per_contact * m,
                "per contact: 2 squarers, 2 products" + ("" if p.friction.name == "paraboloid" else ", sqrt, divider"),
                mult.maker,
            )
        )
    lines.append(BomLine("diode", catalogue.DIODE.part, "", "-", n_g, "1 per y clamp", catalogue.DIODE.maker))
    clamp_c = catalogue.CLAMP_CAPACITOR
    lines.append(
        BomLine(
            "capacitor",
            clamp_c.part,
            _si(catalogue.CLAMP_CAPACITANCE, "F"),
            "5%",
            n_g,
            "1 across each clamp diode",
            clamp_c.maker,
        )
    )
    n_sources = 6 + int(np.count_nonzero(p.q))
    lines += [
        BomLine(
            "DAC",
            catalogue.DAC.part,
            "16 bit +-10 V",
            "-",
            catalogue.packages(n_sources, catalogue.DAC_CHANNELS),
            f"the load inputs a f_ext (6) and a q ({n_sources - 6})"
            + ("" if d.network is None else "; f_ext whitened, L^-1 f_ext, by the controller before the DACs"),
            catalogue.DAC.maker,
        ),
        BomLine(
            "reference",
            catalogue.REFERENCE.part,
            "5.000 V",
            "0.04%",
            1,
            "the DACs' reference",
            catalogue.REFERENCE.maker,
        ),
        BomLine(
            "ADC",
            catalogue.ADC.part,
            "16 bit +-10.24 V",
            "-",
            catalogue.packages(3 * m, catalogue.ADC_CHANNELS),
            f"reads the {3 * m} force outputs x"
            + ("" if d.network is None else " (newtons: contact i's volts times s_i / a, its force unit)"),
            catalogue.ADC.maker,
        ),
        _supply_line(n_packages * opamp.per_package, d.multipliers_per_contact * m),
    ]
    chips = n_packages + d.multipliers_per_contact * m + catalogue.packages(n_sources, 4) + catalogue.packages(3 * m, 8)
    lines += [
        BomLine("capacitor", catalogue.DECOUPLING.part, "100 nF", "10%", 2 * chips, "decoupling, 2 per IC", "Murata"),
        BomLine("capacitor", catalogue.BULK.part, "10 uF", "10%", 2, "bulk, one per rail", "Murata"),
    ]
    return lines


LOAD_ALLOWANCE = 1.25  # the resistor networks' currents on top of the parts' quiescent currents


def _supply_line(amplifiers: int, multipliers: int) -> BomLine:
    """The analog rails' converter, sized for the amplifiers' and multipliers' maximum quiescent
    currents times LOAD_ALLOWANCE."""
    from circuit.hardware import parts as catalogue

    quiescent = amplifiers * catalogue.OPA4192.supply_current + multipliers * catalogue.AD633.supply_current
    needed = LOAD_ALLOWANCE * quiescent
    part, count = catalogue.supply_for(needed)
    return BomLine(
        "power",
        part,
        "+-15 V",
        "-",
        count,
        f"analog rails: {needed * 1e3:.0f} mA per rail ({quiescent * 1e3:.0f} mA quiescent, max, of {amplifiers} "
        f"amplifiers and {multipliers} multipliers, x {LOAD_ALLOWANCE:g} for the resistor networks)",
        catalogue.SUPPLY_MAKER,
    )


ROLE_NAMES = {"int": "integrator inputs", "inv": "inverters", "clamp": "y clamps", "processor": "processors"}


def count_comparison(d: Design) -> list[tuple[str, str, int]]:
    """(item, the paper's count, ours as built)."""
    counts = inventory(d.problem)
    m, paper = counts.m, counts.paper
    return [
        ("integrators", f"4m+6 = {paper['integrators']}", d.problem.state_size),
        ("processors (g and grad_g)", f"2m = {paper['g_processors'] + paper['grad_g_processors']}", 2 * m),
        ("connection weights (resistors for Q, G, G')", f"9m^2+12m = {paper['weights']}", counts.total_weights_nonzero),
        ("all resistors (weights, inverters, clamps, sources)", "-", len(d.resistors)),
    ]


def _si(value: float, unit: str) -> str:
    for factor, prefix in ((1e6, "M"), (1e3, "k"), (1.0, ""), (1e-3, "m"), (1e-6, "u"), (1e-9, "n"), (1e-12, "p")):
        if abs(value) >= factor:
            return f"{value / factor:.4g} {prefix}{unit}"
    return f"{value:.4g} {unit}"


def bom_table(d: Design) -> str:
    """The BOM as a table with the counts beside the paper's (the design's choices, network and notes
    are in ``tolerance.design_report``, which every hardware command prints first)."""
    lines = bill_of_materials(d)
    header = ("category", "part number", "value", "tol", "qty", "role")
    rows = [(l.category, l.part, l.value, l.tolerance, str(l.quantity), l.role) for l in lines]
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
    s = d.scaling
    out = [
        f"Bill of materials: m = {d.problem.m}, friction {d.problem.friction.name}; lam = {s.lam:g} 1/s, "
        f"C = {_si(d.capacitor, 'F')}, R0 = {_si(d.r0, 'ohm')}, {d.volts_per_newton:g} V/N, rails +-{s.rail:g} V, "
        f"friction margin {s.friction_margin:.0%} (forces designed for mu * {1 - s.friction_margin:g})",
    ]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in [header] + rows]
    out.append("")
    out.append("counts: the paper's beside ours")
    for item, paper, ours in count_comparison(d):
        out.append(f"  {item:<52} paper {paper:<16} built {ours}")
    return "\n".join(out)


def network_line(d: Design) -> str:
    """Which weights the circuit builds, and the units of its signals."""
    if d.network is None:
        return f"network: the paper's weights (equation (4) as given); x and z in volts at {d.volts_per_newton:g} V/N"
    units = ", ".join(f"{s:.3g}" for s in d.network.preconditioner.contact_scale)
    return (
        "network: improved (docs/float_model.md): the same circuit with whitened equilibrium rows L^-1 G S "
        f"(weights of the z integrators; the load inputs are L^-1 f_ext) and per-contact force units s = [{units}] N "
        f"(weights of the x integrators; a force is s_i X / a at the outputs), a = {d.volts_per_newton:g} V per unit"
    )


CSV_HEADER = ["Line", "Quantity", "Manufacturer", "Manufacturer Part Number", "Value", "Tolerance", "Category", "Role"]


def bom_csv(d: Design) -> str:
    """The BOM as a distributor's BOM tool reads it: one line per part number, quantity first."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_HEADER)
    for i, l in enumerate(bill_of_materials(d), 1):
        writer.writerow([i, l.quantity, l.maker, l.part, l.value, l.tolerance, l.category, l.role])
    return buffer.getvalue()
