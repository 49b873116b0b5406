"""The op-amp circuit as a KiCad netlist (the S-expression ``export`` format, version D, that
Pcbnew's "Update PCB from netlist" / "Import netlist" reads), written here without KiCad.

Parts and nets are those of the ngspice ``opamp`` form (``circuit.hardware.spice``): every
resistor and integrator capacitor, the OPA4192 stages packed four to a package (SOIC-14), the
clamps' diodes with their capacitors, the paraboloid's AD633s (SOIC-8), decoupling on every package. The load
inputs f<r>, q<j> (DAC outputs), the forces x<j> (ADC inputs) and the processors' outputs gn<k>,
p<j> are nets ending at connectors J1.. , where the DAC/ADC and the processor sheet attach.
"""

from __future__ import annotations

from circuit.hardware.components import Design, far_end, state_nodes
from circuit.hardware.parts import AD633, CLAMP_CAPACITANCE, CLAMP_CAPACITOR, DIODE, OPA4192, resistor_part

# OPA4192 SOIC-14: (out, in-, in+) of units A-D, V+ on 4, V- on 11.
QUAD_PINS = (("1", "2", "3"), ("7", "6", "5"), ("8", "9", "10"), ("14", "13", "12"))
QUAD_SUPPLY = {"4": "+15V", "11": "-15V"}
# AD633 SOIC-8: X1 X2 Y1 Y2 -VS Z W +VS.
AD633_PINS = {"1": "x1", "2": "x2", "3": "y1", "4": "y2", "5": "-15V", "6": "z", "7": "w", "8": "+15V"}


def _stages(d: Design) -> list[tuple[str, str, str]]:
    """Every op-amp stage as (output net, inverting-input net, non-inverting-input net)."""
    stages = [(node, f"n_{node}", "GND") for node in state_nodes(d.problem)]
    stages += [(f"{node[0]}n{node[1:]}", f"ni_{node}", "GND") for node in d.inverted]
    stages += [(f"oc{k + 1}", f"v{k + 1}", f"gn{k + 1}") for k in range(d.problem.n_g)]
    return stages


def _component(ref: str, value: str, footprint: str, part: str) -> str:
    return (
        f'    (comp (ref "{ref}") (value "{value}") (footprint "{footprint}")\n'
        f'      (fields (field (name "MPN") "{part}")))'
    )


def kicad_netlist(d: Design) -> str:
    """The netlist text (nets named after the ngspice nodes)."""
    nets: dict[str, list[tuple[str, str]]] = {}
    comps: list[str] = []

    def connect(net: str, ref: str, pin: str) -> None:
        nets.setdefault(net, []).append((ref, pin))

    for r in d.resistors:
        virtual = far_end(r)
        comps.append(
            _component(r.ref, f"{r.rounded:g}", "Resistor_SMD:R_0603_1608Metric", resistor_part(r.rounded, 0.01))
        )
        connect(r.source, r.ref, "1")
        connect(virtual, r.ref, "2")
    for s, node in enumerate(state_nodes(d.problem)):
        ref = f"C{s + 1}"
        comps.append(_component(ref, f"{d.capacitor:g}", "Capacitor_SMD:C_1206_3216Metric", "C0G 5%"))
        connect(f"n_{node}", ref, "1")
        connect(node, ref, "2")
    stages = _stages(d)
    packages = (len(stages) + 3) // 4
    for u in range(packages):
        ref = f"U{u + 1}"
        comps.append(_component(ref, OPA4192.part, "Package_SO:SOIC-14_3.9x8.7mm_P1.27mm", OPA4192.part))
        for pin, net in QUAD_SUPPLY.items():
            connect(net, ref, pin)
        for unit, pins in enumerate(QUAD_PINS):
            index = 4 * u + unit
            out, inn, inp = stages[index] if index < len(stages) else ("GND", f"unused_{ref}_{unit}", "GND")
            if index >= len(stages):  # a spare unit: a follower with its input grounded
                out = inn = f"spare_{ref}_{unit}"
            for pin, net in zip(pins, (out, inn, inp)):
                connect(net, ref, pin)
        for k, rail in enumerate(("+15V", "-15V")):
            cref = f"C{len(state_nodes(d.problem)) + 2 * u + k + 1}"
            comps.append(_component(cref, "100n", "Capacitor_SMD:C_0603_1608Metric", "GRM188R71H104KA93D"))
            connect(rail, cref, "1")
            connect("GND", cref, "2")
    for k in range(d.problem.n_g):  # the clamp's diode: anode at v, cathode at its op-amp's output
        ref = f"D{k + 1}"
        comps.append(_component(ref, "BAS116", "Package_TO_SOT_SMD:SOT-23", DIODE.part))
        connect(f"v{k + 1}", ref, "1")  # BAS116 SOT-23: 1 anode, 3 cathode, 2 not connected
        connect(f"oc{k + 1}", ref, "3")
        cref = f"CD{k + 1}"  # and the capacitor across it
        comps.append(
            _component(cref, f"{CLAMP_CAPACITANCE * 1e12:g}p", "Capacitor_SMD:C_0603_1608Metric", CLAMP_CAPACITOR.part)
        )
        connect(f"v{k + 1}", cref, "1")
        connect(f"oc{k + 1}", cref, "2")
    if d.problem.friction.name == "paraboloid":
        for i in range(d.problem.m):
            x1, x2, y = f"x{3 * i + 1}", f"x{3 * i + 2}", f"y{i + 1}"
            for n, (name, left, right) in enumerate((("sqa", x1, x1), ("sqb", x2, x2), ("pra", x1, y), ("prb", x2, y))):
                ref = f"U{packages + 4 * i + n + 1}"
                comps.append(_component(ref, AD633.part, "Package_SO:SOIC-8_3.9x4.9mm_P1.27mm", AD633.part))
                roles = {"x1": left, "x2": "GND", "y1": right, "y2": "GND", "z": "GND", "w": f"m{name}{i + 1}"}
                for pin, what in AD633_PINS.items():
                    connect(roles.get(what, what), ref, pin)
    external = sorted(
        {r.source for r in d.resistors if r.source[0] in "fqp"}
        | {f"gn{k + 1}" for k in range(d.problem.n_g)}
        | {n for n in state_nodes(d.problem) if n[0] == "x"}
    )
    for j, net in enumerate(external):
        ref = f"J{j + 1}"
        comps.append(_component(ref, net, "Connector_PinHeader_2.54mm:PinHeader_1x01_P2.54mm_Vertical", "header"))
        connect(net, ref, "1")
    lines = [
        "(export (version D)",
        '  (design (source "gfonet") (tool "gfonet netlist --form kicad"))',
        "  (components",
    ]
    lines += comps
    lines.append("  )")
    lines.append("  (nets")
    for code, (net, nodes) in enumerate(sorted(nets.items()), 1):
        members = " ".join(f'(node (ref "{ref}") (pin "{pin}"))' for ref, pin in nodes)
        lines.append(f'    (net (code "{code}") (name "{net}") {members})')
    lines += ["  )", ")"]
    return "\n".join(lines) + "\n"
