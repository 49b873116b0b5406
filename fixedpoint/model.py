"""The bit-true model: the C core's arithmetic (firmware_c/src/gfo.c) in numpy integers.

Reproduces the core's state bit for bit after every step, for a batch of problems at once (all of
one shape: the same m, friction model and K, and the same format), so that word-length sweeps and
Monte Carlo runs are fast. Every accumulation is exact in int64 (``check_range`` guarantees no
overflow), so the order of the sums does not matter and numpy's sums equal the core's loops.
The rails and the envelope of gfo_problem come as ``fixedpoint.envelope_units.CoreLimits``;
its momentum (gfo.h) as ``FixedPointProblem.momentum``, one setting for the whole batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from circuit.errors import InputError
from fixedpoint.constants import FixedPointProblem
from fixedpoint.core_facts import (
    CONVERGED,
    CYCLE_FACTOR,
    MAX_STEPS,
    MOMENTUM_QUIET,
    MOMENTUM_STEPS,
    OUTSIDE_ENVELOPE,
    PARABOLOID,
    RESTART_CLIP,
    SATURATED,
)
from fixedpoint.envelope_units import NO_LIMITS, CoreLimits, check_raw_state
from fixedpoint.qformat import Q_MAX, round_shift, saturate


@dataclass
class BatchInfo:
    """Per problem of the batch, as gfo_info (same fields, same order): status, steps,
    saturations, last_residual, clamps."""

    status: np.ndarray
    steps: np.ndarray
    saturations: np.ndarray
    last_residual: np.ndarray
    clamps: np.ndarray


def _beyond(vectors: np.ndarray, bound: int) -> bool:
    """|v|^2 > bound^2, exact (Python integers: three squares of 31 bits overflow int64)."""
    return sum(int(v) * int(v) for v in vectors) > int(bound) * int(bound)


class BitTrueModel:
    """A batch of fixed-point solvers; the state is int64 arrays of raw values, shape (B, ...)."""

    def __init__(self, problems, limits: CoreLimits | list[CoreLimits] = NO_LIMITS):
        problems = [problems] if isinstance(problems, FixedPointProblem) else list(problems)
        if not problems:
            raise InputError("problems: at least one problem is needed")
        first = problems[0]
        for i, p in enumerate(problems):
            if (p.m, p.model, p.facets, p.frac_bits, p.momentum) != (
                first.m,
                first.model,
                first.facets,
                first.frac_bits,
                first.momentum,
            ):
                raise InputError(f"problems[{i}]: a batch needs one shape (m, model, K), one format and one momentum")
        self.problems = problems
        self.frac_bits, self.model, self.m, self.facets = first.frac_bits, first.model, first.m, first.facets
        self.momentum = first.momentum

        def stack(name):
            return np.stack([getattr(p, name) for p in problems]).astype(np.int64)

        self.weight_xx, self.weight_xz, self.weight_zx = stack("weight_xx"), stack("weight_xz"), stack("weight_zx")
        self.q, self.mu, self.step_mu = stack("q"), stack("mu"), stack("step_mu")
        self.facet_cos, self.facet_sin = stack("facet_cos"), stack("facet_sin")
        self.step_x, self.step_y, self.step_z = stack("step_x"), stack("step_y"), stack("step_z")
        self._start_state(limits, self.m * self.facets)

    def _start_state(self, limits: CoreLimits | list[CoreLimits], n_g: int) -> None:
        """The rails and envelope per problem, and the cold start (state and wrench zero, no
        momentum) of a batch with n_g multipliers."""
        batch = len(self.problems)
        self.limits = [limits] * batch if isinstance(limits, CoreLimits) else list(limits)
        if len(self.limits) != batch:
            raise InputError(f"limits: one per problem ({batch}), got {len(self.limits)}")
        rails = [lim.rails(n_g) for lim in self.limits]
        self.rail_y = np.stack([rail_y for rail_y, _ in rails])
        self.rail_z = np.stack([rail_z for _, rail_z in rails])
        if self.rail_y.shape != (batch, n_g):
            raise InputError(f"limits: rail_y needs {n_g} values per problem")
        self.outside = np.zeros(batch, bool)
        self.x = np.zeros((batch, 3 * self.m), np.int64)
        self.y = np.zeros((batch, n_g), np.int64)
        self.z = np.zeros((batch, 6), np.int64)
        self.wrench = np.zeros((batch, 6), np.int64)
        self._forget_momentum()

    def _forget_momentum(self) -> None:
        """As the core's gfo_forget_momentum: the delay elements hold the duals, no steps since a
        restart."""
        self.dual_prev = np.concatenate([self.y, self.z], axis=1)
        self.since_restart = np.zeros(self.batch, np.int64)

    @property
    def batch(self) -> int:
        return len(self.problems)

    @property
    def state(self) -> np.ndarray:
        """u = (x, y, z) per problem, raw values, (B, 3m + n_g + 6)."""
        return np.concatenate([self.x, self.y, self.z], axis=1)

    @state.setter
    def state(self, u):
        """Raw states, (B, size) or (size,) for a batch of one, checked as gfo_set_state checks."""
        n, n_g = 3 * self.m, self.y.shape[1]
        raw = check_raw_state(u, n, self.rail_y, self.rail_z)
        if raw.ndim > 2 or raw.size != self.batch * (n + n_g + 6):
            raise InputError(f"state: expected {self.batch} state(s) of {n + n_g + 6} values, got shape {raw.shape}")
        raw = raw.reshape(self.batch, -1)
        self.x, self.y, self.z = raw[:, :n].copy(), raw[:, n : n + n_g].copy(), raw[:, n + n_g :].copy()
        self._forget_momentum()

    def set_wrench(self, raw) -> None:
        """As gfo_set_wrench: the scaled wrench, and whether it is outside each problem's envelope."""
        self.wrench = np.broadcast_to(np.asarray(raw, dtype=np.int64), (self.batch, 6)).copy()
        self.outside = np.array(
            [
                lim.envelope is not None and (_beyond(w[:3], lim.envelope[0]) or _beyond(w[3:], lim.envelope[1]))
                for w, lim in zip(self.wrench, self.limits)
            ]
        )
        self._forget_momentum()

    def _narrow(self, acc, clips):
        return saturate(round_shift(acc, self.frac_bits), clips)

    def _mul(self, a, b, clips):
        return self._narrow(a * b, clips)

    def _extrapolate(self, clips, clamps):
        """The momentum's d^ = [d + beta_k (d - d_prev)], y^ in [0, rail_y], z^ in [-rail_z, rail_z]
        (a clip or a clamp counted), and k, as gfo_momentum_start."""
        one = np.int64(1) << self.frac_bits
        k = np.minimum(self.since_restart + 1, MOMENTUM_STEPS)
        beta = one - (3 * one) // (k + 2)
        dual = np.concatenate([self.y, self.z], axis=1)
        rails = np.concatenate([self.rail_y, self.rail_z], axis=1)
        hat = self._narrow((dual << self.frac_bits) + beta[:, None] * (dual - self.dual_prev), clips)
        clamps += np.sum(np.abs(hat) > rails, axis=1)
        hat = np.clip(hat, -rails, rails)
        n_g = self.y.shape[1]
        hat[:, :n_g] = np.maximum(hat[:, :n_g], 0)
        return hat[:, :n_g], hat[:, n_g:], k

    def _restart(self, dual_new, hat, before, k) -> None:
        """After a momentum step (gfo_momentum_end): the restart test, its differences held within
        +-RESTART_CLIP, and the quiet rule (no dual changed by more than MOMENTUM_QUIET); the delay
        elements take the duals before the step."""
        terms = np.clip(dual_new - hat, -RESTART_CLIP, RESTART_CLIP) * np.clip(
            dual_new - before, -RESTART_CLIP, RESTART_CLIP
        )
        quiet = np.max(np.abs(dual_new - before), axis=1) <= MOMENTUM_QUIET
        self.since_restart = np.where((terms.sum(axis=1) < 0) | quiet, 0, k)
        self.dual_prev = before

    def step(self):
        """One step of the map for every problem; returns (saturations, clamps, largest |change| of
        a signal) per problem, as gfo_step (with momentum: gfo_momentum_start, gfo_step,
        gfo_momentum_end)."""
        F = self.frac_bits
        clips = np.zeros(self.batch, np.int64)
        clamps = np.zeros(self.batch, np.int64)
        x, y, z = self.x, self.y, self.z
        before = np.concatenate([y, z], axis=1)
        if self.momentum:
            y, z, k = self._extrapolate(clips, clamps)
        acc = (
            np.einsum("bij,bj->bi", self.weight_xx, x)
            + np.einsum("bir,br->bi", self.weight_xz, z)
            - self.step_x * self.q
        ).reshape(self.batch, self.m, 3)
        step_t = self.step_x.reshape(self.batch, self.m, 3)[:, :, :2]
        if self.model == PARABOLOID:
            twice = saturate(round_shift(x.reshape(self.batch, self.m, 3)[:, :, :2] * y[:, :, None], F - 1), clips)
            acc[:, :, :2] -= twice * step_t
            acc[:, :, 2] += self.step_mu * y
        else:
            yk = y.reshape(self.batch, self.m, self.facets)
            sums = np.stack(
                [np.einsum("bk,bmk->bm", self.facet_cos, yk), np.einsum("bk,bmk->bm", self.facet_sin, yk)], axis=2
            )
            acc[:, :, :2] -= self._narrow(sums, clips) * step_t
            acc[:, :, 2] += self.step_mu * yk.sum(axis=2)
        x_new = self._narrow(acc.reshape(self.batch, -1), clips)

        xc = x_new.reshape(self.batch, self.m, 3)
        if self.model == PARABOLOID:
            squares = np.minimum(xc[:, :, 0] * xc[:, :, 0] + xc[:, :, 1] * xc[:, :, 1], np.int64(1 << 62))
            g = self._narrow(squares - self.mu * xc[:, :, 2], clips)
        else:
            g = self._narrow(
                self.facet_cos[:, None, :] * xc[:, :, :1]
                + self.facet_sin[:, None, :] * xc[:, :, 1:2]
                - self.mu[:, :, None] * xc[:, :, 2:],
                clips,
            ).reshape(self.batch, -1)
        # the y target max(y + g, 0) held at its rail: a clip at the format's range, else a clamp
        held = g > self.rail_y - y
        clips += np.sum(held & (self.rail_y == Q_MAX), axis=1)
        clamps += np.sum(held & (self.rail_y < Q_MAX), axis=1)
        target = np.where(held, self.rail_y, np.maximum(y + g, 0))
        y_new = y + self._mul(self.step_y, target - y, clips)

        z_new = self._narrow(
            (z << F) + np.einsum("brj,bj->br", self.weight_zx, x_new) - self.step_z * self.wrench, clips
        )
        clamps += np.sum(np.abs(z_new) > self.rail_z, axis=1)
        z_new = np.clip(z_new, -self.rail_z, self.rail_z)

        dual_new = np.concatenate([y_new, z_new], axis=1)
        if self.momentum:
            self._restart(dual_new, np.concatenate([y, z], axis=1), before, k)
        changes = np.concatenate([x_new - x, dual_new - before], axis=1)
        self.x, self.y, self.z = x_new, y_new, z_new
        return clips, clamps, np.max(np.abs(changes), axis=1)

    def run(self, max_steps: int, tolerance: int = 0) -> BatchInfo:
        """As gfo_run, per problem: stop at the first step that passes the convergence test, (a) no
        signal changed by more than tolerance LSBs, or (b) the cycle rule (gfo.h): a step whose
        largest change is at most CYCLE_FACTOR * tolerance, after two such steps in a row, with
        every signal within tolerance of its value two steps back (checked every other step)."""
        if max_steps < 1:
            raise InputError(f"max_steps: must be at least 1, got {max_steps}")
        if tolerance < 0:
            raise InputError(f"tolerance: must be >= 0, got {tolerance}")
        cycle_limit = CYCLE_FACTOR * tolerance
        running = np.ones(self.batch, bool)
        steps, saturations, clamp_count, last, age = (np.zeros(self.batch, np.int64) for _ in range(5))
        snapshot = np.zeros_like(self.state)
        held = np.zeros(self.batch, bool)  # a rail held a signal in the last step run
        for _ in range(max_steps):
            before = (self.x, self.y, self.z, self.dual_prev, self.since_restart[:, None])
            clips, clamps, largest = self.step()
            # problems that have stopped keep their state and their momentum
            after = (self.x, self.y, self.z, self.dual_prev, self.since_restart[:, None])
            self.x, self.y, self.z, self.dual_prev, since = (
                np.where(running[:, None], new, old) for new, old in zip(after, before)
            )
            self.since_restart = since[:, 0]
            steps += running
            saturations += np.where(running, clips, 0)
            clamp_count += np.where(running, clamps, 0)
            held = np.where(running, clamps > 0, held)
            last = np.where(running, largest, last)
            # rule (b): age counts the steps since the snapshot (0: none)
            near = running & (largest > tolerance) & (largest <= cycle_limit)
            take, check = near & (age == 0), near & (age == 2)
            u = self.state
            cycled = check & (np.max(np.abs(u - snapshot), axis=1) <= tolerance)
            snapshot = np.where((take | check)[:, None], u, snapshot)
            age = np.where(near, np.where(take | check, 1, age + 1), np.where(running, 0, age))
            running &= (largest > tolerance) & ~cycled
            if not running.any():
                break
        status = np.where(running, MAX_STEPS, CONVERGED)
        status = np.where((saturations > 0) | held, SATURATED, status)
        status = np.where(self.outside, OUTSIDE_ENVELOPE, status)
        return BatchInfo(status, steps, saturations, last, clamp_count)
