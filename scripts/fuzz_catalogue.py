# mypy: disable-error-code="arg-type,misc,var-annotated"
# (the adversarial API calls below pass arguments of the wrong type on purpose)
"""A seeded catalogue of malformed and adversarial inputs, run through the ``gfonet`` command and
the Python API, with the verdicts that nothing a user feeds gfonet may break:

- no traceback and no internal error (exit status 0, 1 or 2 only; API calls return or raise
  ``circuit.errors.GfonetError``);
- no hang (every run under ``HANG_SECONDS``);
- no wrong success (an exit 0 of ``solve`` is checked again by ``circuit.testing.check_optimality``
  on the reported forces, at the problem's scale);
- under ``--json`` stdout is exactly one strict JSON object (no Infinity or NaN tokens);
- no warning, traceback or solver chatter on the user's streams (stdout and stderr are captured
  at the file-descriptor level, so text written by compiled code is seen too).

    python scripts/fuzz_catalogue.py              # the whole catalogue, a table of the verdicts
    python scripts/fuzz_catalogue.py --sample 40  # a seeded sample of 40 file kinds
    python scripts/fuzz_catalogue.py --shard 0/2  # every second kind, for two processes

Every file kind runs ``solve`` with every method, with and without ``--json``, and ``codegen``,
``netlist`` and ``bom``; the commands run in-process through ``gfonet.cli.main``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import random
import signal
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from circuit import limits

HANG_SECONDS = 10.0
SLOWEST_LISTED = 10  # the summary names this many of the slowest runs
SEED = 2088
METHODS = ("network", "discrete", "reference", "fixed")
CHECK_TOL = {"network": 1e-6, "discrete": 1e-6, "reference": 1e-6, "fixed": 1e-4}
CHATTER = ("Warning", "warning", "Traceback", "DLASCL", "RuntimeWarning", "** On entry")


# --- the catalogue of files ------------------------------------------------------------------
@dataclass(frozen=True)
class Kind:
    """One bad (or edge) input file: ``content`` bytes, or ``special`` for a non-regular file."""

    name: str
    content: bytes = b""
    special: str = ""  # 'fifo', 'dev_zero', 'folder', 'missing', 'link_to_fifo'


def _paper() -> dict:
    return {
        "contacts": [
            {"position": [0, 1, 0], "normal": [0, -1, 0], "mu": 0.6},
            {"position": [1, 0.5, 0], "normal": [-1, 0, 0], "mu": 0.6},
            {"position": [0, -1, 0], "normal": [0, 1, 0], "mu": 0.6},
        ],
        "wrench": [0, 0, 0.988, 0, 0, 0],
        "friction": "paraboloid",
    }


BASES = {
    "paraboloid": _paper(),
    "cone": {**_paper(), "friction": "cone"},
    "pyramid:8": {**_paper(), "friction": "pyramid:8"},
    "pyramid:20": {**_paper(), "friction": "pyramid:20"},
}

# JSON texts substituted for a field's value (text, so that huge integers and literals survive)
BAD_VALUES = {
    "null": "null",
    "true": "true",
    "string_number": '"1"',
    "string_half": '"0.5"',
    "string_word": '"paraboloid"',
    "complex_text": '"1+2j"',
    "empty_list": "[]",
    "empty_object": "{}",
    "object": '{"a": 1}',
    "short_list": "[1, 2]",
    "long_list": "[" + ", ".join(["1"] * 40) + "]",
    "nested_list": "[[1, 2, 3]]",
    "zero": "0",
    "negative_zero": "-0.0",
    "minus_one": "-1",
    "half": "1.5",
    "tiny_1e-300": "1e-300",
    "tiny_1e-308": "1e-308",
    "subnormal": "5e-324",
    "tiny_1e-45": "1.4e-45",
    "huge_1e300": "1e300",
    "huge_1e308": "1e308",
    "minus_huge_1e308": "-1e308",
    "overflow_1e400": "1e400",
    "int_400_digits": "9" * 400,
    "int_5000_digits": "7" * 5000,
    "int_2_63": str(2**63),
    "int_minus_2_31": str(-(2**31)),
    "NaN": "NaN",
    "Infinity": "Infinity",
    "minus_Infinity": "-Infinity",
    "deep_1000": "[" * 1000 + "1" + "]" * 1000,
    "deep_40": "[" * 40 + "1" + "]" * 40,
    "vector_huge": "[1e308, 1e308, 1e308]",
    "vector_tiny": "[1e-308, 0, 0]",
    "vector_nan": "[NaN, 0, 0]",
    "vector_strings": '["1", "2", "3"]',
    "vector_bools": "[true, false, true]",
    "vector_mixed": '[1, "a", null]',
    "six_huge": "[1e308, -1e308, 1e308, 0, 0, 0]",
    "six_tiny": "[0, 0, 1e-300, 0, 0, 0]",
    "six_400_digits": "[" + "9" * 400 + ", 0, 0, 0, 0, 0]",
    "pyramid_64": '"pyramid:64"',
    "pyramid_1000000": '"pyramid:1000000"',
    "pyramid_5000_digits": '"pyramid:' + "9" * 5000 + '"',
    "pyramid_2": '"pyramid:2"',
    "pyramid_minus": '"pyramid:-5"',
    "cone_name": '"cone"',
    "unicode_name": '"p\\u00e4raboloid"',
    "mu_1e300": "1e300",
}

FIELD_PATHS = [
    ("wrench",),
    *[("wrench", i) for i in range(6)],
    ("contacts",),
    ("contacts", 0),
    *[("contacts", c, key) for c in (0, 2) for key in ("position", "normal", "mu", "tangent")],
    *[("contacts", 1, key, k) for key in ("position", "normal") for k in range(3)],
    ("friction",),
    ("Q",),
    ("Q", 0),
    ("Q", 0, 0),
    ("q",),
    ("q", 0),
    ("envelope",),
    ("envelope", "max_force"),
    ("extra_key",),
    ("contacts", 0, "extra_key"),
]


DEFAULTS = {
    "Q": lambda: np.eye(9).tolist(),
    "q": lambda: [0.0] * 9,
    "envelope": lambda: {"max_force": 2, "max_torque": 1},
}


def _set(d, path, marker):
    """Replace the value at ``path`` in d by ``marker`` (an optional field is added first)."""
    node = d
    for key in path[:-1]:
        if isinstance(node, dict) and key not in node:
            node[key] = DEFAULTS[key]()
        node = node[key]
    node[path[-1]] = marker


# the other friction models get the fields whose meaning depends on the model
MODEL_PATHS = [("wrench",), ("wrench", 2), ("contacts", 0, "mu"), ("friction",)]


def _field_kinds() -> list[Kind]:
    kinds = []
    for base_name, base in BASES.items():
        for path in FIELD_PATHS if base_name == "paraboloid" else MODEL_PATHS:
            for value_name, text in BAD_VALUES.items():
                d = json.loads(json.dumps(base))
                _set(d, path, "@@VALUE@@")
                content = json.dumps(d).replace('"@@VALUE@@"', text).encode()
                kinds.append(Kind(f"{base_name}:{'.'.join(map(str, path))}={value_name}", content))
    return kinds


def _structural_kinds(rng: random.Random) -> list[Kind]:
    base = json.dumps(_paper(), indent=1).encode()
    kinds = [Kind(f"truncated@{i}", base[:i]) for i in range(0, len(base), max(1, len(base) // 60))]
    for j in range(120):
        data = bytearray(base)
        for _ in range(rng.randint(1, 4)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        kinds.append(Kind(f"byte_flip#{j}", bytes(data)))
    kinds += [
        Kind("latin1", '{"contacts": [], "wrench": "\xe9"}'.encode("latin-1")),
        Kind("utf16", json.dumps(_paper()).encode("utf-16")),
        Kind("bom_utf8", b"\xef\xbb\xbf" + json.dumps(_paper()).encode()),
        Kind("nul_bytes", b"\x00" * 100),
        Kind("empty", b""),
        Kind("whitespace", b"   \n\t  "),
        Kind("top_list", b"[1, 2, 3]"),
        Kind("top_string", b'"problem"'),
        Kind("top_number", b"42"),
        Kind("deep_objects", b'{"a":' * 5000 + b"1" + b"}" * 5000),
        Kind("deep_lists_100k", b"[" * 100_000 + b"]" * 100_000),
        Kind("big_file_2MB", b'{"contacts": [' + b" " * (2 << 20) + b"]}"),
        Kind("contacts_17", _many_contacts(17)),
        Kind("contacts_33", _many_contacts(33)),
        Kind("contacts_200", _many_contacts(200)),
        Kind("contacts_1000", _many_contacts(1000)),
        Kind("duplicate_keys", b'{"wrench": [0,0,1,0,0,0], "wrench": "x", "contacts": []}'),
    ]
    return kinds


def _many_contacts(m: int, friction: str = "paraboloid") -> bytes:
    contacts = [
        {"position": [math.cos(a), math.sin(a), 0.0], "normal": [-math.cos(a), -math.sin(a), 0.0], "mu": 0.5}
        for a in np.linspace(0, 2 * math.pi, m, endpoint=False)
    ]
    return json.dumps({"contacts": contacts, "wrench": [0, 0, 1, 0, 0, 0], "friction": friction}).encode()


def _edge_kinds() -> list[Kind]:
    """Valid problems at the limits and loads that cannot be held: these must be answered, never
    half-solved."""
    kinds = []
    for friction in ("paraboloid", "cone", "pyramid:3", "pyramid:32"):
        for load in (1e-6, 1e-3, 1.0, 1e3, 1e6):
            d = {**_paper(), "friction": friction, "wrench": [0, 0, load, 0, 0, 0]}
            kinds.append(Kind(f"edge:{friction}:load={load:g}", json.dumps(d).encode()))
        for mu in limits.MU_RANGE:
            d = _paper()
            d["friction"] = friction
            for c in d["contacts"]:
                c["mu"] = mu
            kinds.append(Kind(f"edge:{friction}:mu={mu:g}", json.dumps(d).encode()))
        pull = {
            "contacts": [{"position": [0, 0, 0], "normal": [0, 0, 1], "mu": 0.5}],
            "wrench": [0, 0, 1, 0, 0, 0],
            "friction": friction,
        }
        kinds.append(Kind(f"edge:{friction}:cannot_hold", json.dumps(pull).encode()))
        kinds.append(Kind(f"edge:{friction}:16_contacts", _many_contacts(16, friction)))
    return kinds


def catalogue(seed: int = SEED) -> list[Kind]:
    rng = random.Random(seed)
    specials = [Kind(name, special=name) for name in ("fifo", "dev_zero", "folder", "missing", "link_to_fifo")]
    return _field_kinds() + _structural_kinds(rng) + _edge_kinds() + specials


def _materialise(kind: Kind, folder: Path) -> str:
    path = folder / "problem.json"
    if kind.special == "fifo":
        os.mkfifo(path)
    elif kind.special == "dev_zero":
        return "/dev/zero"
    elif kind.special == "folder":
        path.mkdir()
    elif kind.special == "missing":
        pass
    elif kind.special == "link_to_fifo":
        os.mkfifo(folder / "pipe")
        path.symlink_to(folder / "pipe")
    else:
        path.write_bytes(kind.content)
    return str(path)


# --- running one command, captured at the descriptor level ------------------------------------
@dataclass
class Run:
    kind: str
    argv: list[str]
    code: int | None
    seconds: float
    stdout: str
    stderr: str
    crash: str = ""


class _Timeout(BaseException):  # not caught by the product's own handlers
    pass


def _alarm(signum, frame):
    raise _Timeout


@contextlib.contextmanager
def _captured():
    """Python's and the C runtime's stdout and stderr, both into temporary files."""
    files = [tempfile.TemporaryFile(mode="w+b"), tempfile.TemporaryFile(mode="w+b")]
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    streams = (sys.stdout, sys.stderr)
    out, err = io.StringIO(), io.StringIO()
    texts: dict[str, str] = {}
    os.dup2(files[0].fileno(), 1)
    os.dup2(files[1].fileno(), 2)
    sys.stdout, sys.stderr = out, err
    try:
        yield texts
    finally:
        sys.stdout, sys.stderr = streams
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)
        for name, f, py in (("stdout", files[0], out), ("stderr", files[1], err)):
            f.seek(0)
            texts[name] = py.getvalue() + f.read().decode(errors="replace")
            f.close()


def run_cli(kind: str, argv: list[str], limit: float = HANG_SECONDS + 2) -> Run:
    from gfonet.cli import main

    code, crash = None, ""
    start = time.perf_counter()
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, limit)
    with _captured() as texts:
        try:
            code = main(argv)
        except _Timeout:
            crash = "timeout"
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else 2
        except BaseException as err:  # the verdict 'traceback'
            crash = f"{type(err).__name__}: {err}"[:300]
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
    return Run(kind, argv, code, time.perf_counter() - start, texts["stdout"], texts["stderr"], crash)


# --- verdicts ------------------------------------------------------------------------------
def _strict_json(text: str):
    def refuse(token):
        raise ValueError(f"non-standard token {token}")

    return json.loads(text, parse_constant=refuse)


def wrong_success(run: Run, path: str) -> str:
    """'' if an exit-0 solve's forces pass the independent check, else why not."""
    from circuit.problem import load_problem
    from circuit.testing import check_optimality

    if run.code != 0 or run.argv[0] != "solve" or "--json" not in run.argv:
        return ""
    report = json.loads(run.stdout)
    if report["status"] != "solved":
        return f"exit 0 with status {report['status']}"
    problem = load_problem(path)
    x = np.array([f["local"] for f in report["forces"]], dtype=float).ravel()
    tol = CHECK_TOL[run.argv[run.argv.index("--method") + 1]]
    check = check_optimality(problem, x, tol=tol)
    friction = check.friction
    if problem.friction.name == "cone":  # the exact Coulomb cone, which the reference solves
        xc = x.reshape(problem.m, 3)
        outside = np.hypot(xc[:, 0], xc[:, 1]) - problem.mu * xc[:, 2]
        friction = float(np.max(np.maximum(outside, 0) / np.hypot(1, problem.mu))) / problem.force_scale
    if not (check.equilibrium <= tol and friction <= tol):
        return f"solved but equilibrium {check.equilibrium:.2e}, friction {friction:.2e} of the force scale"
    return ""


def verdicts(run: Run, path: str) -> list[str]:
    """The failed checks of one run (empty: it held)."""
    failed = []
    if run.crash:
        failed.append("hang" if run.crash == "timeout" else f"traceback ({run.crash})")
    elif run.code not in (0, 1, 2):
        failed.append(f"exit status {run.code} ({run.stderr.strip()[:200]})")
    if run.seconds > HANG_SECONDS:
        failed.append(f"slow ({run.seconds:.1f} s)")
    if any(word in run.stdout + run.stderr for word in CHATTER):
        failed.append("chatter on the user's streams")
    if "--json" in run.argv and not run.crash:
        try:
            report = _strict_json(run.stdout)
            if not isinstance(report, dict) or run.stdout.count("\n") != 1:
                failed.append("stdout is not exactly one JSON object")
            elif run.code == 2 and report.get("status") != "error":
                failed.append("bad input without a JSON error")
        except ValueError as err:
            failed.append(f"stdout is not strict JSON ({err})")
    if not failed and "--json" in run.argv:
        why = wrong_success(run, path)
        if why:
            failed.append(f"wrong success: {why}")
    if run.code == 2 and not run.stderr.startswith("gfonet: error: "):
        failed.append("a refusal without its one-line message")
    return failed


def commands(path: str, folder: Path) -> list[list[str]]:
    runs = [["solve", path, "--method", m] + (["--json"] if js else []) for m in METHODS for js in (False, True)]
    runs.append(["codegen", path, "--out", str(folder / "code")])
    runs.append(["netlist", path, "--out", str(folder / "circuit.cir")])
    runs.append(["bom", path])
    return runs


def run_kind(kind: Kind) -> list[tuple[Run, list[str]]]:
    results = []
    with tempfile.TemporaryDirectory(prefix="gfonet-fuzz-") as tmp:
        folder = Path(tmp)
        path = _materialise(kind, folder)
        for argv in commands(path, folder):  # one codegen and one netlist run: no output is reused
            run = run_cli(kind.name, argv)
            results.append((run, verdicts(run, path)))
    return results


def run_sample(count: int, seed: int = SEED) -> list[str]:
    """``count`` seeded (kind, command) pairs, one run each: the CI-sized campaign. Returns the
    failures."""
    rng = random.Random(seed)
    kinds = catalogue(seed)
    failures = []
    for kind in rng.sample(kinds, count):
        with tempfile.TemporaryDirectory(prefix="gfonet-fuzz-") as tmp:
            path = _materialise(kind, Path(tmp))
            argv = rng.choice(commands(path, Path(tmp)))
            run = run_cli(kind.name, argv)
            failures += [f"{kind.name} {' '.join(argv[:1] + argv[2:])}: {v}" for v in verdicts(run, path)]
    return failures


# --- adversarial API calls ---------------------------------------------------------------------
def api_calls() -> list[tuple[str, Callable[[], object]]]:
    """(name, call) pairs; each must return or raise GfonetError, never anything else."""
    from circuit.discrete import DiscreteScheme, run_discrete
    from circuit.problem import Contact, GraspProblem, paper_example
    from circuit.simulate import settle
    from circuit.testing import check_optimality
    from fixedpoint.core import FixedPointSolver
    from fixedpoint.model import BitTrueModel
    from gfonet import solve

    p = paper_example()
    contact = p.contacts[0]
    scheme = DiscreteScheme(0.1, 0.5, 0.5)
    core = FixedPointSolver(p).core
    model = BitTrueModel(core.fixed)
    ring = [Contact.make([math.cos(a), math.sin(a), 0], [-math.cos(a), -math.sin(a), 0], 0.5) for a in range(33)]
    bad_numbers = [None, "1", "0.5", 1 + 2j, True, float("nan"), float("inf"), -1.0, 0, 1.5, 10**400, [1], {}]
    calls: list[tuple[str, Callable[[], object]]] = [
        ("solve(None)", lambda: solve(None)),
        ("solve(dict)", lambda: solve(p.to_dict())),
        ("solve(method=1)", lambda: solve(p, method=1)),
        ("solve(method='x')", lambda: solve(p, method="x")),
        ("solve(friction=7)", lambda: solve(p, friction=7)),
        ("solve(friction='pyramid:64')", lambda: solve(p, friction="pyramid:64")),
        ("solve(friction='pyramid:1000000')", lambda: solve(p, friction="pyramid:1000000")),
        ("GraspProblem(generator)", lambda: GraspProblem((c for c in p.contacts), p.wrench)),
        ("GraspProblem(None)", lambda: GraspProblem(None, p.wrench)),
        ("GraspProblem(33 contacts)", lambda: GraspProblem(tuple(ring), np.zeros(6))),
        ("GraspProblem(str contacts)", lambda: GraspProblem("abc", np.zeros(6))),
        ("GraspProblem(complex Q)", lambda: GraspProblem(p.contacts, p.wrench, Q=np.eye(9) * (1 + 1j))),
        ("GraspProblem(str Q)", lambda: GraspProblem(p.contacts, p.wrench, Q="eye")),
        ("GraspProblem(wrench 1e-300)", lambda: GraspProblem(p.contacts, [0, 0, 1e-300, 0, 0, 0])),
        ("GraspProblem(wrench 1e308)", lambda: GraspProblem(p.contacts, [0, 0, 1e308, 0, 0, 0])),
        ("GraspProblem(q 1e308)", lambda: GraspProblem(p.contacts, p.wrench, q=[1e308] * 9)),
        ("FixedPointSolver(33 contacts)", lambda: FixedPointSolver(GraspProblem(tuple(ring), np.zeros(6)))),
        ("FixedPointSolver(None)", lambda: FixedPointSolver(None)),
        ("settle(tol=-1)", lambda: settle(p, tol=-1)),
        ("settle(tol=nan)", lambda: settle(p, tol=float("nan"))),
        ("settle(None)", lambda: settle(None)),
        ("run_discrete(max_steps=1.5)", lambda: run_discrete(p, scheme, max_steps=1.5)),
        ("run_discrete(tol=0)", lambda: run_discrete(p, scheme, tol=0)),
        ("run_discrete(scheme=None)", lambda: run_discrete(p, None)),
        ("core.state = -2^31", lambda: setattr(core, "state", np.full(core.fixed.state_size, -(2**31)))),
        ("core.state = 0.5", lambda: setattr(core, "state", np.full(core.fixed.state_size, 0.5))),
        ("core.state = 'x'", lambda: setattr(core, "state", "x")),
        ("BitTrueModel.state = -2^31", lambda: setattr(model, "state", np.full(core.fixed.state_size, -(2**31)))),
        ("BitTrueModel.state = ragged", lambda: setattr(model, "state", [[1, 2], [3]])),
        ("check_optimality(complex x)", lambda: check_optimality(p, np.zeros(9) + 1j)),
        ("check_optimality(tol=True)", lambda: check_optimality(p, np.zeros(9), tol=True)),
        ("check_optimality(None)", lambda: check_optimality(None, np.zeros(9))),
    ]
    for value in bad_numbers:
        calls += [
            (f"solve(lam={value!r:.30})", lambda v=value: solve(p, method="reference", lam=v)),
            (f"solve(max_steps={value!r:.30})", lambda v=value: solve(p, method="fixed", max_steps=v)),
            (f"Contact.make(mu={value!r:.30})", lambda v=value: Contact.make(contact.position, contact.normal, v)),
            (f"Contact.make(position={value!r:.30})", lambda v=value: Contact.make(v, contact.normal, 0.5)),
            (f"Contact.make(normal=[{value!r:.30}]*3)", lambda v=value: Contact.make([0, 0, 0], [v] * 3, 0.5)),
            (f"settle(lam={value!r:.30})", lambda v=value: settle(p, lam=v, max_time=10)),
            (f"settle(tol={value!r:.30})", lambda v=value: settle(p, tol=v, max_time=10)),
            (f"run_discrete(max_steps={value!r:.30})", lambda v=value: run_discrete(p, scheme, max_steps=v)),
            (f"check_optimality(tol={value!r:.30})", lambda v=value: check_optimality(p, np.zeros(9), tol=v)),
        ]
    return calls


def run_api_call(name: str, call: Callable[[], object]) -> list[str]:
    from circuit.errors import GfonetError

    failed = []
    start = time.perf_counter()
    with _captured() as texts:
        try:
            call()
        except GfonetError as err:
            if not str(err).startswith(f"{err.field}:"):
                failed.append(f"message does not start with its field: {err}")
        except Exception as err:
            failed.append(f"{type(err).__name__}: {err}"[:300])
    if time.perf_counter() - start > HANG_SECONDS:
        failed.append("slow")
    if any(word in texts["stdout"] + texts["stderr"] for word in CHATTER):
        failed.append("chatter")
    return failed


# --- the campaign --------------------------------------------------------------------------
def campaign(kinds: list[Kind], with_api: bool = True, progress: Callable[[str], None] | None = None) -> dict:
    import warnings

    warnings.simplefilter("default")  # a warning the product lets through is seen, not hidden
    counts: Counter = Counter()
    failures: list[str] = []
    timed: list[tuple[float, str]] = []  # (seconds, run) of every run, for the slowest ones
    for i, kind in enumerate(kinds):
        for run, failed in run_kind(kind):
            counts["runs"] += 1
            counts[f"exit {run.code}"] += 1
            timed.append((run.seconds, f"{kind.name} {' '.join(run.argv[:1] + run.argv[2:])}"))
            if "--json" in run.argv:
                counts["json runs"] += 1
            for verdict in failed:
                counts[verdict.split(" (")[0].split(":")[0]] += 1
                failures.append(f"{kind.name} {' '.join(run.argv[:1] + run.argv[2:])}: {verdict}")
                if progress:
                    progress(f"FAIL {failures[-1]}")
        if progress and (i + 1) % 25 == 0:
            progress(f"{i + 1}/{len(kinds)} kinds, {counts['runs']} runs, {len(failures)} failures {dict(counts)}")
    if with_api:
        for name, call in api_calls():
            counts["api calls"] += 1
            for verdict in run_api_call(name, call):
                counts["api failures"] += 1
                failures.append(f"api {name}: {verdict}")
    slowest = sorted(timed, reverse=True)[:SLOWEST_LISTED]
    return {"kinds": len(kinds), "counts": dict(counts), "slowest": slowest, "failures": failures}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sample", type=int, help="a seeded sample of this many kinds (default: all)")
    parser.add_argument("--shard", default="0/1", help="i/n: every n-th kind from the i-th")
    parser.add_argument("--seed", type=int, default=SEED)
    parser.add_argument("--json", help="also write the summary to this file")
    parser.add_argument("--runs", type=int, help="only this many seeded (kind, command) runs and the API calls")
    args = parser.parse_args(argv)
    if args.runs:
        failures = run_sample(args.runs, args.seed)
        failures += [f"api {name}: {why}" for name, call in api_calls() for why in run_api_call(name, call)]
        print("\n".join(failures) or f"{args.runs} runs and the API calls: no failure")
        return 1 if failures else 0
    kinds = catalogue(args.seed)
    # a seeded order, so that a shard or a run cut short covers every part of the catalogue
    kinds = random.Random(args.seed).sample(kinds, args.sample or len(kinds))
    index, count = map(int, args.shard.split("/"))
    kinds = kinds[index::count]
    start = time.perf_counter()
    summary = campaign(kinds, with_api=index == 0, progress=lambda m: print(m, file=sys.stderr, flush=True))
    summary["seconds"] = time.perf_counter() - start
    print(f"{summary['kinds']} file kinds, {summary['counts'].get('runs', 0)} runs in {summary['seconds']:.0f} s")
    for key, value in sorted(summary["counts"].items()):
        print(f"  {key:<40} {value}")
    for seconds, run in summary["slowest"]:
        print(f"  slow: {seconds:6.2f} s  {run}")
    for line in summary["failures"][:50]:
        print(f"FAIL {line}")
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=1))
    return 1 if summary["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
