"""The share of Monte Carlo circuits that hold under Coulomb friction with the default friction
margin, for pyramid:20 and cone designs (docs/hardware.md section 4).

    python scripts/coulomb_holding.py [--samples 1000] [--cases paper sphere real] [--real 12]
        [--friction pyramid:20 cone]

For each case (the paper's example, the 4-contact 5 cm sphere holding 1 kg, and the resistible
grasps among the first ``--real`` of real_grasps(50, seed=12)), designs the circuit as the
commands do and prints one table row: the network built, the margin used, the share of circuits
settled, the share holding (slip margin >= 0 at every loaded contact), the smallest and the
1st-percentile slip margin, the 99th-percentile force error and the CPU time. A study, not a test.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from circuit.hardware.components import FRICTION_MARGIN, Scaling, design, holdable
from circuit.hardware.real_grasps import real_grasps, sphere_1kg_4_contacts
from circuit.hardware.tolerance import Tolerances, monte_carlo
from circuit.problem import ProblemError, paper_example

FRICTIONS = ("pyramid:20", "cone")


def cases(which: list[str], real: int, frictions=FRICTIONS):
    for friction in frictions:
        if "paper" in which:
            yield f"paper, {friction}", paper_example(friction)
        if "sphere" in which:
            yield f"sphere 1 kg, {friction}", sphere_1kg_4_contacts(friction)
        if "real" in which:
            for i, grasp in enumerate(real_grasps(50, seed=12, friction=friction)[:real]):
                if holdable(grasp):
                    yield f"real #{i} m={grasp.m}, {friction}", grasp


def row(name: str, grasp, samples: int, margin: float) -> str:
    try:
        d = design(grasp, Scaling(friction_margin=margin))
        start = time.process_time()
        result = monte_carlo(d, Tolerances(), samples, seed=0)
    except ProblemError as err:
        return f"| {name} | refused: {' '.join(str(err).split())[:120]} |"
    s = result.summary()
    slip = result.slip_margin[result.settled]
    p99 = s["force_error"]["p99"]
    low = f"{slip.min():.3g} | {np.percentile(slip, 1, method='lower'):.3g}" if slip.size else "- | -"
    return (
        f"| {name} | {d.network_name} | {d.scaling.friction_margin:.3g} | {s['settled_share']:.1%} | "
        f"{s['holding_share']:.2%} | {low} | {'-' if p99 is None else f'{p99:.3g}'} | "
        f"{time.process_time() - start:.1f} |"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--cases", nargs="+", default=["paper", "sphere", "real"], choices=["paper", "sphere", "real"])
    parser.add_argument("--real", type=int, default=12, help="how many of the seeded real grasps to try")
    parser.add_argument("--margin", type=float, default=FRICTION_MARGIN)
    parser.add_argument("--friction", nargs="+", default=list(FRICTIONS), choices=FRICTIONS)
    args = parser.parse_args(argv)
    print("| case | network | margin | settled | holding | slip margin min | 1 % | force error p99 | CPU s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, grasp in cases(args.cases, args.real, args.friction):
        print(row(name, grasp, args.samples, args.margin), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
