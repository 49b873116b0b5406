"""The op-amp circuit as built, its right-hand side written out for a batch of circuits.

``circuit.hardware.tolerance`` integrates it for the Monte Carlo; each circuit of the batch has its
own parts (``components.opamp_nonideal``). See ``BatchedCircuit``.
"""

from __future__ import annotations

import numpy as np

from circuit.hardware.components import Design, Parts, opamp_nonideal
from circuit.hardware.parts import OPA4192
from circuit.network import constraint_values, multiplier_pull


class BatchedCircuit:
    """The op-amp circuit of ``problem`` with one set of non-ideal blocks per circuit (the dict of
    ``components.opamp_nonideal`` for a batch of B circuits), its right-hand side written out for
    the whole batch, with the integrators' rates held within ``slew``. The x and z rates are the
    numbers of ``fig1_diagram(problem, 1.0, nonideal=...).compile().rhs``; the y rates are the
    clamp's (``components`` module docstring): max(g block's output, clamp gain * -y + clamp
    offset), which Fig. 1's sum_y and limiter give only for exact parts (tests/test_tolerance.py
    compares both).

    Fewer and larger numpy operations than the generic block diagram: the weights Q, G' and G
    of every circuit in one (B, 3m+6, 3m+6) matrix on (x, z), the processors written out with
    elementwise products (no BLAS call for them: its threads fight over a loaded machine), and
    no signal dictionary."""

    def __init__(self, problem, nonideal: dict, slew: np.ndarray) -> None:
        self.n_x, self.n_g = 3 * problem.m, problem.n_g
        n_x = self.n_x
        self.constraints = problem.constraints
        self.slew = slew

        def value(block: str, name: str) -> np.ndarray:
            return np.asarray(getattr(nonideal[block], name), dtype=float)

        def gain(block: str) -> np.ndarray:
            return 1.0 + value(block, "gain_error")

        batch = value("int_x", "gain_error").shape[0]

        def per_circuit(values: np.ndarray, size: int) -> np.ndarray:
            return np.broadcast_to(values, (batch, size))

        weights = np.zeros((batch, n_x + 6, n_x + 6))  # rows (x, z) of the rates, columns (x, z)
        weights[:, :n_x, :n_x] = -problem.Q * gain("Q")
        weights[:, :n_x, n_x:] = problem.G.T * gain("G_T")
        weights[:, n_x:, :n_x] = -problem.G * gain("G")
        self.weights = weights
        # the constant inputs: -q and -f_ext through their sources' gains
        self.constant = np.concatenate(
            [per_circuit(-problem.q * gain("q"), n_x), per_circuit(-problem.wrench * gain("f_ext"), 6)], axis=1
        )
        banks = (("int_x", n_x), ("int_y", self.n_g), ("int_z", 6))

        def joined(name: str) -> np.ndarray:
            return np.concatenate([per_circuit(value(bank, name), size) for bank, size in banks], axis=1)

        self.rate_gain = 1.0 + joined("gain_error")
        self.offset, self.leakage = joined("offset"), joined("leakage")
        self.low, self.high = joined("rail_low"), joined("rail_high")
        self.stages = {
            name: (gain(name), value(name, "offset"), value(name, "rail_low"), value(name, "rail_high"))
            for name in ("g", "grad_g", "clamp")
        }
        friction = problem.friction
        self.paraboloid, self.mu = friction.name == "paraboloid", problem.mu
        # the pyramid's processors are linear in x and y, with facet normals shared by the contacts
        # but for the normal component -mu_i cos(pi/K): (cos a_j (k,), sin a_j (k,), that (m, 1))
        self.facets = None
        if friction.name.startswith("pyramid"):
            normals = self.constraints.grad(np.zeros((problem.m, 3)))  # (m, k, 3)
            self.facets = (normals[0, :, 0], normals[0, :, 1], normals[:, :1, 2])

    def _unclipped(self, name: str, v: np.ndarray) -> np.ndarray:
        gain, offset, _, _ = self.stages[name]
        return gain * v + offset

    def _stage(self, name: str, v: np.ndarray) -> np.ndarray:
        _, _, low, high = self.stages[name]
        return np.clip(self._unclipped(name, v), low, high)

    def _processors(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The exact g(x) (B, n_g) and grad_g(x)' y (B, 3m), before the processors' flaws."""
        if self.facets is not None:  # facet j of contact i: (cos a_j, sin a_j, -mu_i cos(pi/K)) . x_i
            xc, yc = x.reshape(len(x), -1, 3, 1), y.reshape(len(y), len(self.mu), -1)
            cos, sin, normal = self.facets
            g = (xc[:, :, 0] * cos + xc[:, :, 1] * sin + xc[:, :, 2] * normal).reshape(len(x), -1)
            pull = np.stack([(yc * cos).sum(axis=2), (yc * sin).sum(axis=2), (yc * normal).sum(axis=2)], axis=2)
            pull = pull.reshape(x.shape)
        elif self.paraboloid:  # g_i = |t_i|^2 - mu_i n_i, grad_g y = (2 t_i y_i, -mu_i y_i)
            t1, t2, normal_force = (x.reshape(len(x), -1, 3)[:, :, c] for c in range(3))
            g = t1**2 + t2**2 - self.mu * normal_force
            pull = np.stack([2 * t1 * y, 2 * t2 * y, -self.mu * y], axis=2).reshape(x.shape)
        else:
            g, pull = constraint_values(self.constraints, x), multiplier_pull(self.constraints, x, y)
        return g, pull

    def _clamp(self, g: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The y integrators' inputs -v / b: max(g as the processor gives it, -k y + offset)."""
        return np.maximum(self._stage("g", g), self._unclipped("clamp", -y))

    def rhs(self, u: np.ndarray) -> np.ndarray:
        n_x, n_g = self.n_x, self.n_g
        out = np.clip(u, self.low, self.high)  # what the integrators' outputs give (at their rails)
        x, y = out[:, :n_x], out[:, n_x : n_x + n_g]
        xz = np.concatenate([x, out[:, n_x + n_g :]], axis=1)
        linear = np.matmul(self.weights, xz[:, :, None])[:, :, 0] + self.constant
        g, pull = self._processors(x, y)
        linear[:, :n_x] -= self._stage("grad_g", pull)
        _, _, low, high = self.stages["clamp"]
        y_in = np.clip(self._clamp(g, y), low, high)
        inputs = np.concatenate([linear[:, :n_x], y_in, linear[:, n_x:]], axis=1)
        rate = self.rate_gain * (inputs + self.offset - self.leakage * u)
        pushing_out = ((u >= self.high) & (rate > 0)) | ((u <= self.low) & (rate < 0))
        rate = np.where(pushing_out, 0.0, rate)
        return np.clip(rate, -self.slew, self.slew)

    def at_rail(self, u: np.ndarray) -> np.ndarray:
        """Which circuits (B,) have some node at a rail in state u (B, n): an integrator, a
        processor's output or a clamp node."""
        n_x, n_g = self.n_x, self.n_g
        out = np.clip(u, self.low, self.high)
        x, y = out[:, :n_x], out[:, n_x : n_x + n_g]
        g, pull = self._processors(x, y)
        nodes = [(u, self.low, self.high), (self._clamp(g, y), *self.stages["clamp"][2:])]
        nodes += [(self._unclipped(name, v), *self.stages[name][2:]) for name, v in (("g", g), ("grad_g", pull))]
        return np.any(np.concatenate([(v <= low) | (v >= high) for v, low, high in nodes], axis=1), axis=1)


def built(d: Design, parts: Parts) -> BatchedCircuit:
    """The circuits of design ``d`` built from ``parts`` (a batch), with the op-amps' rails and
    slew limit: what the Monte Carlo integrates."""
    return BatchedCircuit(d.problem, opamp_nonideal(d, parts, rails=True), slew_limit(d))


def slew_limit(d: Design) -> np.ndarray:
    """The fastest each integrator's output can move (OPA4192 slew rate), in state units per
    time constant: |dV/dt| <= slew is |du/dtau| <= slew / (lam * volts per unit)."""
    return OPA4192.slew / (d.scaling.lam * d.state_scale())
