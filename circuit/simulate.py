"""Simulation of the network: continuous time (scipy) and the discrete-time map the C core runs.

Continuous time is integrated in the dimensionless time tau = lam * t, so lam only rescales the
time axis (Theorem 2: a larger lam converges faster, to the same answer); results are reported in
seconds.

Convergence criterion (both simulations): the natural residual |F(u)| / force_scale, i.e. how fast
the state still moves for lam = 1, is at most ``tol``. It is zero exactly at an equilibrium, and
equilibria are exactly the KKT points (Lemma 1). A wrench the grasp cannot resist has no
equilibrium: z then drifts for ever, the criterion is never met and the status is ``not_settled``
after ``max_time`` (never a hang, never a converged answer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.integrate
from scipy.integrate import solve_ivp

from circuit import limits
from circuit.errors import InputError, InputTypeError
from circuit.network import (
    KKTResiduals,
    initial_state,
    kkt_residuals,
    natural_residual,
    network_jacobian,
    network_rhs,
    split_state,
)
from circuit.problem import GraspProblem

DEFAULT_TOL = 1e-10
DEFAULT_MAX_TIME = 2e4  # in time constants 1/lam
STALL_CALLS = 50_000  # right-hand-side calls one chunk of settle may take before it counts as stalled
STALL_FALLBACK = "BDF"
INTEGRATORS = ("LSODA", "BDF", "Radau", "RK45", "RK23", "DOP853")  # scipy.integrate's step-by-step solvers
IMPLICIT = ("LSODA", "BDF", "Radau")  # given the network's exact Jacobian


@dataclass
class SettleResult:
    """How a run ended. ``status`` is 'converged' or 'not_settled'."""

    status: str
    message: str
    u: np.ndarray
    time: float  # seconds (continuous) or steps (discrete)
    residual: float
    kkt: KKTResiduals

    @property
    def success(self) -> bool:
        return self.status == "converged"


def _wrench_function(problem, wrench):
    if wrench is None:
        return lambda t: problem.wrench
    if callable(wrench):
        return wrench
    fixed = np.asarray(wrench, dtype=float)
    return lambda t: fixed


def _check_start(problem, u0):
    u0 = initial_state(problem) if u0 is None else np.asarray(u0, dtype=float)
    if u0.shape != (problem.state_size,):
        raise ValueError(f"u0: expected {problem.state_size} values (3m + n_g + 6), got shape {u0.shape}")
    _, y0, _ = split_state(problem, u0)
    if np.any(y0 < 0):
        raise ValueError("u0: the multipliers y must start >= 0")
    return u0


def _check_lam(lam):
    limits.positive_real(lam, "lam")


def _check_problem(problem):
    if not isinstance(problem, GraspProblem):
        raise InputTypeError(f"problem: expected a circuit.problem.GraspProblem, got {type(problem).__name__}")


def simulate(
    problem: GraspProblem,
    t_span,
    lam: float = 1.0,
    u0=None,
    wrench=None,
    t_eval=None,
    method: str = "LSODA",
    rtol: float = 1e-10,
    atol: float | None = None,
):
    """Integrate equation (4) over ``t_span`` seconds; ``wrench`` is None, a 6-vector or f(t).

    Returns scipy's OdeResult with dense output (``sol``), times in seconds. Any start with
    y >= 0 is allowed; y stays >= 0 (Theorem 1) up to the integrator's round-off.
    """
    _check_problem(problem)
    _check_lam(lam)
    return _integrate(
        problem, t_span, lam, _check_start(problem, u0), _wrench_function(problem, wrench), t_eval, method, rtol, atol
    )


class _Stalled(Exception):
    """The integrator used more right-hand-side calls than a chunk may take."""


def _integrate(problem, t_span, lam, u0, wrench_of_t, t_eval, method, rtol=1e-10, atol=None):
    atol = 1e-13 * problem.force_scale if atol is None else atol
    t0, t1 = t_span

    def rhs(tau, u):
        return network_rhs(problem, u, wrench_of_t(tau / lam), 1.0)

    tau_eval = None if t_eval is None else lam * np.asarray(t_eval)
    sol = solve_ivp(
        rhs, (lam * t0, lam * t1), u0, method=method, t_eval=tau_eval, rtol=rtol, atol=atol, dense_output=True
    )
    sol.t = sol.t / lam
    dense = sol.sol
    sol.sol = lambda t: dense(lam * np.asarray(t))
    return sol


def _settle_chunk(problem, u0, tau_span, method, max_calls, rtol=1e-10):
    """The state after the span of time constants ``tau_span`` under the problem's wrench, or None
    when the integrator failed. The integrator is stepped by hand and stopped between steps once it
    has used ``max_calls`` right-hand-side calls (raises _Stalled): never from inside a step, since
    LSODA is not re-entrant and one left mid-step spoils the next run in the process."""
    atol = 1e-13 * problem.force_scale
    implicit = {"jac": lambda tau, u: network_jacobian(problem, u)} if method in IMPLICIT else {}
    solver = getattr(scipy.integrate, method)(
        lambda tau, u: network_rhs(problem, u, problem.wrench, 1.0),
        tau_span[0],
        u0,
        tau_span[1],
        rtol=rtol,
        atol=atol,
        **implicit,
    )
    while solver.status == "running":
        if solver.nfev > max_calls:
            raise _Stalled
        solver.step()
    return solver.y if solver.status == "finished" else None


def settle(
    problem: GraspProblem,
    lam: float = 1.0,
    u0=None,
    tol: float = DEFAULT_TOL,
    max_time: float = DEFAULT_MAX_TIME,
    method: str = "LSODA",
    progress=None,
) -> SettleResult:
    """Run the network under the problem's constant wrench until it settles or ``max_time``
    (in units of 1/lam) has passed; time in the result is in seconds.

    The run goes in chunks of growing length. LSODA is fast on these problems but can stall (tens
    of thousands of tiny steps) on the smoothed cone when a contact sits at the vertex; a chunk
    that needs more than ``STALL_CALLS`` right-hand-side calls is redone with BDF, and if BDF
    stalls too the run ends as ``not_settled`` saying so. ``progress(seconds, residual)``, if given,
    is called after every chunk."""
    _check_problem(problem)
    _check_lam(lam)
    tol, max_time = limits.positive_real(tol, "tol"), limits.positive_real(max_time, "max_time")
    if method not in INTEGRATORS:
        raise InputError(f"method: unknown integrator {method!r} (one of {', '.join(INTEGRATORS)})", "method")
    u = _check_start(problem, u0)

    def advance(u, span):
        try:
            end = _settle_chunk(problem, u, span, method, STALL_CALLS)
        except _Stalled:
            try:
                end = _settle_chunk(problem, u, span, STALL_FALLBACK, STALL_CALLS)
            except _Stalled:
                return None, (
                    f"the integrator stalled ({method} and {STALL_FALLBACK} "
                    f"each took over {STALL_CALLS} calls for the chunk at {span[0]:g} time constants)"
                )
        if end is None:
            return None, f"the integrator ({method}) failed"
        u = np.array(end)
        # Theorem 1: y stays >= 0; the integrator's round-off can leave -1e-17, which is not a state
        _, y, _ = split_state(problem, u)
        np.maximum(y, 0.0, out=y)
        return u, ""

    return settle_in_chunks(problem, u, lam, tol, max_time, advance, progress)


def settle_in_chunks(
    problem: GraspProblem, u, lam: float, tol: float, max_time: float, advance, progress=None
) -> SettleResult:
    """Advance a network from u in chunks of growing length (time constants) until its natural
    residual is <= tol or ``max_time`` has passed. ``advance(u, (tau0, tau1))`` returns the state
    at tau1 and "", or None and why it could not get there; ``progress(seconds, residual)`` hears
    of every chunk."""
    tau, chunk = 0.0, 10.0
    while True:
        end, failure = advance(u, (tau, tau + chunk))
        if end is None:
            res = float(natural_residual(problem, u))
            return SettleResult("not_settled", failure, u, tau / lam, res, kkt_residuals(problem, u))
        u, tau = end, tau + chunk
        res = float(natural_residual(problem, u))
        if progress is not None:
            progress(tau / lam, res)
        if res <= tol:
            return SettleResult(
                "converged", f"settled to residual {res:.2e}", u, tau / lam, res, kkt_residuals(problem, u)
            )
        if tau >= max_time:
            kkt = kkt_residuals(problem, u)
            return SettleResult(
                "not_settled",
                f"no equilibrium reached after {tau:g} time constants: residual {res:.2e}, "
                f"equilibrium error {kkt.equilibrium:.2e} (the grasp may not resist this wrench)",
                u,
                tau / lam,
                res,
                kkt,
            )
        chunk = min(2 * chunk, max_time - tau)


def tracking(problem: GraspProblem, wrench_of_t, t_end: float, lam: float, optimum_of_t, n_samples: int = 200, u0=None):
    """Follow a moving load: the network's forces against the instantaneous optimum.

    ``optimum_of_t(t)`` gives the optimal forces (3m) at time t (for example from a reference
    solver). Returns (t, x(t), x*(t), relative error |x - x*| / |x*|).
    """
    t = np.linspace(0.0, t_end, n_samples)
    sol = simulate(problem, (0.0, t_end), lam, u0, wrench_of_t, t_eval=t)
    if not sol.success:
        raise RuntimeError(f"tracking: the integration failed at t = {sol.t[-1]:.6g} s: {sol.message}")
    x = sol.y[: 3 * problem.m].T
    x_star = np.array([optimum_of_t(ti) for ti in t])
    err = np.linalg.norm(x - x_star, axis=1) / np.maximum(np.linalg.norm(x_star, axis=1), 1e-300)
    return t, x, x_star, err
