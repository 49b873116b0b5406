"""The op-amp circuit as built, its right-hand side written out for a batch of circuits.

``circuit.hardware.tolerance`` integrates it for the Monte Carlo; each circuit of the batch has its
own parts (``components.opamp_nonideal``). See ``BatchedCircuit``.
"""

from __future__ import annotations

import numpy as np

from circuit.hardware import compiled_circuit
from circuit.hardware.components import Design, Parts, opamp_nonideal
from circuit.hardware.parts import OPA4192


class BatchedCircuit:
    """The op-amp circuit of ``problem`` with one set of non-ideal blocks per circuit (the dict of
    ``components.opamp_nonideal`` for a batch of B circuits), its right-hand side compiled
    (``circuit.hardware.compiled_circuit``), with the integrators' rates held within ``slew``. The
    x and z rates are the numbers of ``fig1_diagram(problem, 1.0, nonideal=...).compile().rhs``;
    the y rates are the clamp's (``components`` module docstring): max(g block's output, clamp
    gain * -y + clamp offset), which Fig. 1's sum_y and limiter give only for exact parts
    (tests/test_tolerance.py compares both). ``arrays`` are the kernels' arguments for the batch."""

    def __init__(self, problem, nonideal: dict, slew: np.ndarray) -> None:
        self.n_x, self.n_g = n_x, n_g = 3 * problem.m, problem.n_g
        self.batch = batch = np.shape(nonideal["int_x"].gain_error)[0]
        self.state_size = problem.state_size

        def per_circuit(values, size: int) -> np.ndarray:
            return np.broadcast_to(np.asarray(values, dtype=float), (batch, size))

        def value(block: str, name: str, size: int) -> np.ndarray:
            return per_circuit(getattr(nonideal[block], name), size)

        def gain(block: str, size: int) -> np.ndarray:
            return 1.0 + value(block, "gain_error", size)

        weights = np.zeros((batch, n_x + 6, n_x + 6))  # rows (x, z) of the rates, columns (x, z)
        weights[:, :n_x, :n_x] = -problem.Q * np.asarray(1.0 + nonideal["Q"].gain_error)
        weights[:, :n_x, n_x:] = problem.G.T * np.asarray(1.0 + nonideal["G_T"].gain_error)
        weights[:, n_x:, :n_x] = -problem.G * np.asarray(1.0 + nonideal["G"].gain_error)
        # the constant inputs: -q and -f_ext through their sources' gains
        constant = np.concatenate([-problem.q * gain("q", n_x), -problem.wrench * gain("f_ext", 6)], axis=1)
        banks = (("int_x", n_x), ("int_y", n_g), ("int_z", 6))

        def joined(name: str) -> np.ndarray:
            return np.concatenate([value(bank, name, size) for bank, size in banks], axis=1)

        fields = ("offset", "leakage", "rail_low", "rail_high")
        state = np.stack([1.0 + joined("gain_error"), *(joined(name) for name in fields)], axis=1)

        def stage(name: str, size: int) -> list[np.ndarray]:
            return [gain(name, size), *(value(name, field, size) for field in ("offset", "rail_low", "rail_high"))]

        slew = np.broadcast_to(np.asarray(slew, dtype=float), (problem.state_size,))
        self.arrays = (
            *(np.ascontiguousarray(a) for a in (weights, constant, state)),
            np.ascontiguousarray(np.stack(stage("g", n_g) + stage("clamp", n_g), axis=1)),
            np.ascontiguousarray(np.stack(stage("grad_g", n_x), axis=1)),
            np.ascontiguousarray(slew),
            _geometry(problem),
        )

    def rates(self, rows, u: np.ndarray) -> np.ndarray:
        """The rates (len(rows), n) of the circuits ``rows`` of the batch in the states u."""
        rows, u = self._checked(rows, u)
        out = np.empty(u.shape)
        compiled_circuit.rates(rows, u, *self.arrays, out)
        return out

    def rhs(self, u: np.ndarray) -> np.ndarray:
        """The rates (B, n) of every circuit of the batch in the states u (B, n); a batch of one
        circuit takes any number of states."""
        return self.rates(self._every(u), u)

    def at_rail(self, u: np.ndarray) -> np.ndarray:
        """Which circuits (B,) have some node at a rail in state u (B, n): an integrator, a
        processor's output or a clamp node."""
        rows, u = self._checked(self._every(u), u)
        out = np.empty(len(u), dtype=np.bool_)
        compiled_circuit.at_rail(rows, u, *self.arrays, out)
        return out

    def _every(self, u) -> np.ndarray:
        """The rows for states u (B, n), one per circuit (or all for the one circuit of a batch of one)."""
        if self.batch == 1:
            return np.zeros(len(u), dtype=np.int64)
        if len(u) != self.batch:
            raise ValueError(f"u: expected {self.batch} states, one per circuit of the batch, got {len(u)}")
        return np.arange(self.batch)

    def _checked(self, rows, u) -> tuple[np.ndarray, np.ndarray]:
        """rows and u as the kernels take them, after the checks the kernels do not make."""
        rows, u = np.asarray(rows, dtype=np.int64), np.ascontiguousarray(u, dtype=float)
        in_batch = rows.size == 0 or 0 <= rows.min() <= rows.max() < self.batch
        if u.shape != (len(rows), self.state_size) or not in_batch:
            raise ValueError(
                f"u: expected {len(rows)} states of {self.state_size} for circuits of a batch of {self.batch}, "
                f"got shape {u.shape}"
            )
        return rows, u


def _geometry(problem) -> tuple:
    """The friction model's part of the kernels' arguments (``compiled_circuit`` docstring)."""
    friction, constraints = problem.friction, problem.constraints
    mu = np.ascontiguousarray(constraints.mu, dtype=float) * np.ones(problem.m)
    none = np.zeros(0)
    if friction.name.startswith("pyramid"):  # facet normals shared by the contacts but for -mu_i cos(pi/K)
        normals = constraints.grad(np.zeros((problem.m, 3)))  # (m, k, 3)
        facets = (np.ascontiguousarray(normals[0, :, 0]), np.ascontiguousarray(normals[0, :, 1]))
        return (compiled_circuit.PYRAMID, *facets, np.ascontiguousarray(normals[:, 0, 2]), mu, 0.0)
    if friction.name == "paraboloid":
        return (compiled_circuit.PARABOLOID, none, none, none, mu, 0.0)
    return (compiled_circuit.CONE, none, none, none, mu, float(constraints.eps))


def built(d: Design, parts: Parts) -> BatchedCircuit:
    """The circuits of design ``d`` built from ``parts`` (a batch), with the op-amps' rails and
    slew limit: what the Monte Carlo integrates."""
    return BatchedCircuit(d.problem, opamp_nonideal(d, parts, rails=True), slew_limit(d))


def slew_limit(d: Design) -> np.ndarray:
    """The fastest each integrator's output can move (OPA4192 slew rate), in state units per
    time constant: |dV/dt| <= slew is |du/dtau| <= slew / (lam * volts per unit)."""
    return OPA4192.slew / (d.scaling.lam * d.state_scale())
