"""The library API: solve a grasp problem by a named method and get a result object.

    import gfonet
    from circuit.problem import paper_example

    result = gfonet.solve(paper_example(), method="network")
    result.status, result.forces, result.residuals

The command line (``gfonet.cli``) only parses arguments and formats this result.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from circuit import limits
from circuit.errors import InputError, InputTypeError
from circuit.problem import GraspProblem, ProblemError

METHODS = ("network", "discrete", "reference", "fixed")
STATUSES = ("solved", "cannot_hold", "not_settled", "saturated", "check_failed", "solver_failed")
# An answer is reported solved only if its equilibrium residual and friction violation, relative
# to the problem's force scale, are within these (the float methods settle to about 1e-9; the C
# core's error budget is 1e-5 relative, docs/fixedpoint.md).
CHECK_TOL = {"network": 1e-6, "discrete": 1e-6, "reference": 1e-6, "fixed": 1e-4}


@dataclass(frozen=True)
class Residuals:
    """How well forces x answer the problem: |G x + f_ext| (N, N m), the largest friction-model
    violation (for ``cone``: of the exact Coulomb cone) and the largest Coulomb slip ratio
    |tangential| / (mu normal)."""

    equilibrium: float
    friction: float
    coulomb_slip_ratio_max: float


@dataclass(frozen=True)
class SolveResult:
    """The outcome of ``solve``. ``status`` is 'solved' (exit 0 of the command), or one of
    'infeasible', 'not_settled', 'saturated', 'solver_failed'; ``forces`` are the contact forces
    (m, 3) in the contact frames, None when the method proved that none exist."""

    status: str
    method: str
    friction: str
    forces: np.ndarray | None
    residuals: Residuals | None
    message: str = ""
    diagnostics: dict[str, Any] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.status == "solved"


def _model_constraints(problem: GraspProblem, xc: np.ndarray) -> np.ndarray:
    """g of the model at forces xc (m, 3); for ``cone`` the exact Coulomb cone (the reference's
    model; the network's smoothed cone lies inside it)."""
    if problem.friction.name == "cone":
        return np.hypot(xc[:, 0], xc[:, 1]) - problem.mu * xc[:, 2]
    return problem.constraints.g(xc)


def friction_violation(problem: GraspProblem, x: np.ndarray) -> float:
    """Largest constraint violation of the model (for ``cone``: of the exact Coulomb cone)."""
    return float(max(np.max(_model_constraints(problem, x.reshape(problem.m, 3))), 0.0))


def residuals(problem: GraspProblem, x: np.ndarray) -> Residuals:
    return Residuals(
        equilibrium=float(np.linalg.norm(problem.G @ x + problem.wrench)),
        friction=friction_violation(problem, x),
        coulomb_slip_ratio_max=float(np.max(problem.coulomb_ratio(x))),
    )


def relative_residuals(problem: GraspProblem, x: np.ndarray) -> tuple[float, float]:
    """(|G x + f_ext| / F, largest first-order distance outside the friction set / F), F the
    force scale: the feasibility part of ``circuit.testing.check_optimality``, at the problem's
    own scale so that neither underflows for small loads. For ``cone`` the set is Coulomb's exact
    cone (the reference's model; the network's smoothed cone lies inside it)."""
    F = problem.force_scale
    xc = x.reshape(problem.m, 3)
    g = _model_constraints(problem, xc)
    if problem.friction.name == "cone":
        grad_norm = np.hypot(1.0, problem.mu)
    else:
        grad_norm = np.linalg.norm(problem.constraints.grad(xc), axis=-1)
    distance = np.maximum(g, 0.0) / np.maximum(grad_norm, np.finfo(float).tiny)
    return float(np.linalg.norm(problem.G @ x + problem.wrench)) / F, float(np.max(distance, initial=0.0)) / F


def solve(
    problem: GraspProblem,
    method: str = "network",
    friction: str | None = None,
    lam: float = 1000.0,
    max_steps: int | None = None,
    network: str | None = None,
    momentum: bool | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> SolveResult:
    """Solve ``problem`` by ``method``: 'network' (equation 4 in continuous time), 'discrete' (the
    Euler map the C core runs, in float), 'reference' (Clarabel) or 'fixed' (the C core through its
    binding). ``friction`` overrides the problem's model; ``lam`` is the network's gain (1/s);
    ``max_steps`` the step budget of 'fixed' and 'discrete'.

    ``network``: 'improved' or 'paper' sets 'network', 'discrete' and 'fixed' up from the problem's
    data and design envelope alone (docs/float_model.md, no solver); 'dual' runs 'network' and
    'discrete' on the dual network (six integrators, docs/float_model.md, "The dual network"; from
    the data alone, for Q = d I and q = 0; the cone as Coulomb's exact cone); 'tuned' runs 'discrete' and 'fixed' on
    the paper's network with the scaling and steps tuned at the reference optimum (a solver first;
    the finest resolution at this one load, docs/fixedpoint.md). None: 'network' and 'discrete' run
    the dual network where it applies, else the improved network where its setup exists;
    'fixed' the core's dual map for the pyramid, else the improved network, where the setup
    exists in the compiled format (the core's paraboloid dual map only with network='dual'); where
    it does not,
    'network' runs the problem as given and 'discrete' and 'fixed' the tuned network, said in the
    message.

    ``momentum`` (methods 'discrete' and 'fixed' on a network set up from the data, 'network' on
    the dual network: its second-order circuit) adds momentum and restart on the dual integrators (docs/float_model.md, "Momentum on the dual integrators",
    and docs/fixedpoint.md; same equilibria, fewer steps); None uses it wherever the network
    has it (the dual network always; the improved network's float map for the pyramid and the
    paraboloid, its C core for the pyramid up to ``fixedpoint.core.MOMENTUM_DEFAULT_CONTACTS``
    contacts).
    ``progress(seconds, residual)`` is called after every chunk of a 'network' run (simulated time
    and natural residual).

    A load that cannot be held is found first (``circuit.certificate``) and answered
    'cannot_hold' with the certificate; an answer a method calls converged is checked
    (``relative_residuals`` within ``CHECK_TOL``) before it is reported 'solved'. Bad arguments
    raise ``circuit.errors.GfonetError`` (a ValueError or TypeError) naming the argument."""
    problem, lam, max_steps = _checked_arguments(problem, method, friction, lam, max_steps, network)
    if momentum is not None and not isinstance(momentum, bool):
        raise InputTypeError(f"momentum: expected True, False or None, got {momentum!r}")
    if momentum is not None and method == "reference":
        raise InputError("momentum: runs with method 'network', 'discrete' or 'fixed', not 'reference'")
    if progress is not None and not callable(progress):
        raise InputTypeError(
            f"progress: expected a function (seconds, residual) or None, got {type(progress).__name__}"
        )
    check_network_choice(network, method, momentum)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        certificate = _certificate(problem)
        if certificate is not None:
            return SolveResult(
                "cannot_hold",
                method,
                problem.friction.name,
                None,
                None,
                certificate.text(),
                {"certificate": certificate.to_dict()},
            )
        status, x, details = _run(problem, method, _Options(lam, max_steps, network, momentum, progress))
    message = details.pop("message", "")
    if x is not None and not np.all(np.isfinite(x)):
        status, x, message = _not_finite(status), None, f"{message}; the method returned non-finite forces"
    if status == "solved":
        equilibrium, violation = relative_residuals(problem, np.ravel(x))
        if not (equilibrium <= CHECK_TOL[method] and violation <= CHECK_TOL[method]):
            status = "check_failed"
            message += (
                f"; the answer fails the check: equilibrium {equilibrium:.2e} and friction violation "
                f"{violation:.2e} of the force scale (tolerance {CHECK_TOL[method]:g})"
            )
    return SolveResult(
        status=status,
        method=method,
        friction=problem.friction.name,
        forces=None if x is None else np.reshape(x, (problem.m, 3)),
        residuals=None if x is None else residuals(problem, np.ravel(x)),
        message=message,
        diagnostics=details,
    )


def _not_finite(status: str) -> str:
    return "check_failed" if status == "solved" else status


def _checked_arguments(problem, method, friction, lam, max_steps, network):
    """The arguments of ``solve``, validated (the same messages as the command line's)."""
    if not isinstance(problem, GraspProblem):
        raise InputTypeError(f"problem: expected a circuit.problem.GraspProblem, got {type(problem).__name__}")
    if not isinstance(method, str) or method not in METHODS:
        raise InputError(f"method: unknown method {method!r} (one of {', '.join(METHODS)})"[:300])
    if friction is not None:
        problem = problem.with_friction(friction)
    lam = limits.real_number(lam, "lam")
    if not lam > 0:
        raise InputError(f"lam: must be a finite number > 0, got {lam!r}")
    if max_steps is not None:
        max_steps = limits.positive_count(max_steps, "max_steps", limits.MAX_STEPS)
    if method == "network":  # the dual network has six integrators whatever m is
        dual = network in (None, "dual")
        limits.check_simulated(
            problem.state_size, problem.mu, "method", max_state=None if dual else limits.MAX_NETWORK_STATE
        )
    if method == "discrete":  # the Euler map of the same network: its size is no problem, its mu is
        limits.check_simulated(problem.state_size, problem.mu, "method", max_state=None)
    return problem, lam, max_steps


NETWORK_CHOICES = ("improved", "dual", "paper", "tuned")


def check_network_choice(network, method: str, momentum) -> None:
    """``network`` of ``solve``: None, 'improved' or 'paper' (set up from the envelope: methods
    'network', 'discrete', 'fixed'), 'dual' (the dual network, from the data alone: 'network',
    'discrete', and 'fixed' for the pyramid) or 'tuned' (the paper's network with the scaling and steps tuned at the
    reference optimum: 'discrete' and 'fixed', without momentum)."""
    if network is None:
        return
    if network not in NETWORK_CHOICES:
        raise InputError(f"network: expected one of {', '.join(NETWORK_CHOICES)}, got {network!r}"[:300])
    runners = _runners_of(network)
    if method not in runners:
        raise InputError(f"network: {network!r} runs with method {' or '.join(map(repr, runners))}, not {method!r}")
    if network == "tuned" and momentum:
        raise InputError("momentum: runs on a network set up from the envelope, not on 'tuned'")
    if method == "network" and momentum and network not in (None, "dual"):
        raise InputError("momentum: the continuous-time circuit has it for the dual network only")


def _certificate(problem):
    from circuit.certificate import find_certificate

    return find_certificate(problem)


@dataclass(frozen=True)
class _Options:
    """What the methods take beside the problem (as validated by ``solve``)."""

    lam: float
    max_steps: int | None
    network: str | None
    momentum: bool | None
    progress: Callable[[float, float], None] | None


def _run(problem, method, options: _Options):
    """(status, x, details) of the method; a failure of its inner solvers becomes 'solver_failed'
    (the load can be held, as no certificate was found, but this method gave no answer)."""
    from circuit.discrete import NoStableScheme
    from circuit.reference import ReferenceSolverError

    try:
        status, x, details = _runners_of(options.network)[method](problem, options)
    except ReferenceSolverError as err:
        # Clarabel ended neither solved nor provably infeasible (e.g. AlmostPrimalInfeasible)
        return "solver_failed", None, {"message": f"reference solver: {err}"}
    except NoStableScheme as err:
        return "solver_failed", None, {"message": f"discrete: {err}"}
    if status == "infeasible":  # a method's own verdict, not backed by a verified certificate
        return "solver_failed", x, {**details, "message": details.get("message", "") + "; no verified certificate"}
    return status, x, details


def _reference(problem, options):
    from circuit.reference import reference_solve

    ref = reference_solve(problem)
    return ("solved" if ref.status == "optimal" else ref.status), ref.x, {"message": ref.message}


def _network(problem, options):
    """The default of method 'network': the dual network where it applies (docs/float_model.md,
    "The dual network"), else the improved network where the envelope setup exists ("The improved network"), else equation (4) on the problem as given (the paper's
    weights), saying why."""
    return _dual_first(_dual_circuit, _primal_network, problem, options)


def _dual_first(dual_runner, primal_runner, problem, options):
    """``dual_runner`` where the dual network applies, else ``primal_runner``, saying why the dual
    network was refused (by default also a paraboloid whose load is so large against mu that the
    dual network would climb for that many steps, circuit.dual_network.PARABOLOID_DUAL_RATIO)."""
    from circuit.dual_network import PARABOLOID_DUAL_RATIO, paraboloid_ratio

    try:
        ratio = paraboloid_ratio(problem)
        if ratio > PARABOLOID_DUAL_RATIO:
            raise ProblemError(
                f"friction: the paraboloid's load over mu is {ratio:.3g} N, above {PARABOLOID_DUAL_RATIO:g}: "
                "its optimum grows with the load's square and the dual network would climb for as many steps"
            )
        return dual_runner(problem, options)
    except ProblemError as err:
        if options.momentum and primal_runner is _primal_network:
            raise ProblemError(f"momentum: needs the dual network, which is refused: {err}") from None
        status, x, details = primal_runner(problem, options)
        details["message"] += f" (the dual network's setup was refused: {err.field})"
        return status, x, details


def _primal_network(problem, options):
    limits.check_simulated(problem.state_size, problem.mu, "method")  # where the dual network was refused
    try:
        made = _design(problem, "improved")
    except ProblemError as err:
        status, x, details = _fall_back(_plain_network, problem, options, err, "the paper's weights")
        return status, x, {**details, "network": "paper"}
    return _settle_design(made, options)


def _fall_back(runner, problem, options, refused: ProblemError, what: str):
    """``runner``'s outcome where the improved network's setup was ``refused``, saying which
    network ran (``what``) and why; momentum asked for explicitly needs the improved network."""
    if options.momentum:
        raise ProblemError(f"momentum: needs the improved network, which is refused: {refused}")
    status, x, details = runner(problem, options)
    details["network_refused"] = str(refused)
    details["message"] += f"; {what} (the improved network's setup was refused: {refused.field})"
    return status, x, details


def _plain_network(problem, options):
    from circuit.network import split_state
    from circuit.reference import reference_solve
    from circuit.simulate import settle

    result = settle(problem, lam=options.lam, progress=options.progress)
    details = {"message": result.message, "settle_time_s": result.time, "lam": options.lam}
    x, _, _ = split_state(problem, result.u)
    if result.success:
        return "solved", x, details
    if reference_solve(problem).status == "infeasible":
        details["message"] += "; the reference solver confirms the grasp cannot resist this wrench"
        return "infeasible", x, details
    return "not_settled", x, details


def _discrete(problem, options):
    """The default of method 'discrete': the dual network's map with momentum (unless switched off)
    where it applies; else, for the pyramid and the paraboloid, the improved network's map with
    momentum where the envelope setup exists;
    otherwise the paper's network with the step rule tuned at the reference optimum, saying why (the
    cone's map has no step rule from the envelope that converges: its curvature y / |t| has no
    bound)."""
    return _dual_first(_dual_map, _primal_discrete, problem, options)


def _primal_discrete(problem, options):
    from circuit.friction import Paraboloid, Pyramid

    try:
        if not isinstance(problem.friction, (Paraboloid, Pyramid)):
            raise ProblemError("friction: the cone's map has no step rule from the envelope")
        made = _design(problem, "improved")
    except ProblemError as err:
        return _fall_back(
            _tuned_discrete, problem, options, err, "the paper's network with steps tuned at the reference optimum"
        )
    return _map_of_design(made, options)


def _tuned_discrete(problem, options):
    from circuit.discrete import DEFAULT_MAX_STEPS, run_discrete, stable_scheme
    from circuit.network import split_state
    from circuit.reference import reference_solve

    ref = reference_solve(problem)
    if ref.status != "optimal":
        return ref.status, None, {"message": ref.message}
    scheme = stable_scheme(problem, ref.state)
    result = run_discrete(problem, scheme, max_steps=options.max_steps or DEFAULT_MAX_STEPS)
    details = {
        "message": result.message,
        "steps": int(result.time),
        "network": "tuned",
        "scheme": {name: np.asarray(getattr(scheme, name)).tolist() for name in ("step_x", "step_y", "step_z")},
    }
    x, _, _ = split_state(problem, result.u)
    return _map_outcome(result), _unless_diverged(result, x), details


def _fixed(problem, options):
    """The default of method 'fixed': the C core set up from the data and the envelope, rails and
    envelope test included, where that setup exists in the compiled format: the dual map with
    momentum for the pyramid (Q = d I, q = 0), else the improved network; else scaled and stepped
    at the reference optimum, saying why. The paraboloid's dual map in the core runs only when asked
    for (``network='dual'``): its envelope bounds are loose, so it is refused on most grasps and
    resolves the forces to about 1e-4 where the tuned setup reaches 1e-7 (docs/fixedpoint.md)."""
    from fixedpoint.binding import COMPILED_FRAC_BITS
    from fixedpoint.constants import check_supported
    from fixedpoint.qformat import FormatError

    try:
        check_supported(problem, COMPILED_FRAC_BITS)
    except FormatError as err:
        raise ProblemError(str(err)) from None
    if not core_dual_by_default(problem):
        return _primal_fixed(problem, options)
    return _dual_first(_dual_fixed, _primal_fixed, problem, options)


def core_dual_by_default(problem: GraspProblem) -> bool:
    """Whether the C core's default setup (method 'fixed', codegen) tries the dual map first: for
    the pyramid; the paraboloid's dual core runs only with network='dual' (see ``_fixed``)."""
    from circuit.friction import Pyramid

    return isinstance(problem.friction, Pyramid)


def _primal_fixed(problem, options):
    try:
        return _designed_fixed(problem, replace(options, network="improved"))
    except ProblemError as err:
        return _fall_back(
            _tuned_fixed, problem, options, err, "the paper's network scaled and stepped at the reference optimum"
        )


def _tuned_fixed(problem, options):
    """The C core in its compiled format (through the binding), scaled and stepped at the
    reference optimum."""
    from circuit.reference import reference_solve
    from fixedpoint.core import DEFAULT_MAX_STEPS, FixedPointSolver
    from fixedpoint.qformat import FormatError

    ref = reference_solve(problem)
    if ref.status != "optimal":  # the scaling needs the optimum's size
        return ref.status, None, {"message": ref.message}
    try:
        solver = FixedPointSolver(problem, u_star=ref.state)
    except FormatError as err:
        raise ProblemError(str(err)) from None
    status, x, details = fixed_outcome(solver, solver.solve(options.max_steps or DEFAULT_MAX_STEPS))
    return status, x, {**details, "network": "tuned"}


def _dual_circuit(problem, options):
    """The dual network in continuous time (circuit.dual_network), one time constant 1/lam, as the
    second-order circuit with restart unless momentum is switched off."""
    from circuit.dual_network import dual_network, settle_dual

    momentum = options.momentum is not False
    net = dual_network(problem)
    result = settle_dual(net, lam=options.lam, progress=options.progress, momentum=momentum)
    details = {
        "message": result.message,
        "settle_time_s": result.time,
        "lam": options.lam,
        "network": "dual",
        "momentum": momentum,
    }
    return _map_outcome(result), result.forces, details


def _dual_map(problem, options):
    """The dual network's map, with momentum unless switched off (circuit.dual_network)."""
    from circuit.dual_network import DEFAULT_MAX_STEPS, dual_network, run_dual_map

    momentum = options.momentum is not False
    net = dual_network(problem)
    result = run_dual_map(net, momentum=momentum, max_steps=options.max_steps or DEFAULT_MAX_STEPS)
    details = {"message": result.message, "steps": int(result.time), "network": "dual", "momentum": momentum}
    return _map_outcome(result), result.forces, details


def _dual_fixed(problem, options):
    """The C core's dual map set up from the envelope alone (``fixedpoint.dual_setup``), with the
    core's momentum unless switched off."""
    from fixedpoint.core import DEFAULT_MAX_STEPS, FixedPointSolver
    from fixedpoint.qformat import FormatError

    momentum = options.momentum is not False
    try:
        solver = FixedPointSolver(problem, network="dual", momentum=momentum)
    except FormatError as err:
        raise ProblemError(str(err)) from None
    status, x, details = fixed_outcome(solver, solver.solve(options.max_steps or DEFAULT_MAX_STEPS))
    return status, x, {**details, "network": "dual", "momentum": momentum}


def _design(problem, network):
    from circuit.preconditioning import design

    try:
        return design(problem, network)
    except ValueError as err:  # the envelope's bounds could not be built (named by field)
        raise ProblemError(str(err)) from None


def _designed_network(problem, options):
    return _settle_design(_design(problem, options.network), options)


def _settle_design(made, options):
    """Equation (4) in continuous time on the equivalent problem of a network made from the data
    and the envelope: the same circuit with the weights of docs/float_model.md ("The improved
    network"), settled with one time constant 1/lam for every integrator (no solver)."""
    from circuit.network import split_state
    from circuit.simulate import settle

    result = settle(made.problem, lam=options.lam, progress=options.progress)
    x = made.preconditioner.forces(split_state(made.problem, result.u)[0])
    details = {"message": result.message, "settle_time_s": result.time, "lam": options.lam, "network": made.network}
    return ("solved" if result.success else "not_settled"), x, details


def _designed_discrete(problem, options):
    return _map_of_design(_design(problem, options.network), options)


def _map_of_design(made, options):
    """The float map of a network made from the data and the envelope (no solver), with momentum on
    its dual integrators if asked, or by default where the friction model allows it."""
    from circuit.acceleration import accelerated
    from circuit.discrete import DEFAULT_MAX_STEPS, run_discrete
    from circuit.friction import Paraboloid, Pyramid
    from circuit.network import split_state

    momentum = options.momentum
    if momentum is None:
        momentum = isinstance(made.problem.friction, (Paraboloid, Pyramid))
    scheme = accelerated(made) if momentum else made.scheme()
    result = run_discrete(made.problem, scheme, max_steps=options.max_steps or DEFAULT_MAX_STEPS)
    x = made.preconditioner.forces(split_state(made.problem, result.u)[0])
    details = {"message": result.message, "steps": int(result.time), "network": made.network, "momentum": momentum}
    return _map_outcome(result), _unless_diverged(result, x), details


def _map_outcome(result) -> str:
    return "solved" if result.success else "not_settled"


def _unless_diverged(result, x):
    """The forces of a map's run, None when it diverged (its last finite state is no answer)."""
    return x if np.isfinite(result.residual) else None


def _designed_fixed(problem, options):
    """The C core set up from the data and the envelope (no solver), its rails and envelope test
    included (``fixedpoint.scaling.design_limits``)."""
    from fixedpoint.core import DEFAULT_MAX_STEPS, FixedPointSolver, default_momentum
    from fixedpoint.qformat import FormatError

    momentum = default_momentum(problem) if options.momentum is None else options.momentum
    try:
        solver = FixedPointSolver(problem, network=options.network, momentum=momentum)
    except FormatError as err:
        raise ProblemError(str(err)) from None
    status, x, details = fixed_outcome(solver, solver.solve(options.max_steps or DEFAULT_MAX_STEPS))
    return status, x, {**details, "network": options.network, "momentum": momentum}


def fixed_outcome(solver, result):
    """(status, x, details) of a FixedPointResult: 'solved' only when the core converged without
    saturation; 'saturated' and 'not_settled' (step budget spent) otherwise."""
    status = {
        "converged": "solved",
        "saturated": "saturated",
        "max_steps": "not_settled",
        "outside_envelope": "not_settled",  # the load is beyond the design's envelope
    }[result.status]
    details = {
        "message": result.message,
        "format": result.format,
        "steps": result.steps,
        "saturations": result.saturations,
        "last_residual_lsb": result.last_residual,
        "tolerance_lsb": solver.tolerance,
    }
    scaling = solver.setup.scaling
    if hasattr(scaling, "contact_scale"):  # the improved network's per-contact units
        details["force_units"] = scaling.contact_scale.tolist()
    else:
        details["force_unit"], details["length_unit"] = scaling.force, scaling.length
    if status == "saturated":
        details["message"] += f"; {result.saturations} saturations: the forces are not to be trusted"
    return status, np.ravel(result.forces), details


_DESIGNED_RUNNERS = {"network": _designed_network, "discrete": _designed_discrete, "fixed": _designed_fixed}
_TUNED_RUNNERS = {"discrete": _tuned_discrete, "fixed": _tuned_fixed}
_DUAL_RUNNERS = {"network": _dual_circuit, "discrete": _dual_map, "fixed": _dual_fixed}
_RUNNERS = {"network": _network, "discrete": _discrete, "reference": _reference, "fixed": _fixed}


def _runners_of(network):
    """The methods a ``network`` choice runs, by method name."""
    return {None: _RUNNERS, "tuned": _TUNED_RUNNERS, "dual": _DUAL_RUNNERS}.get(network, _DESIGNED_RUNNERS)
