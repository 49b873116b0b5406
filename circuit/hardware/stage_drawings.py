"""Each stage type of the op-amp circuit drawn with its parts and values (schemdraw, the
``schematic`` extra): the inverting integrator, the unity inverter, the y clamp (a follower of
gn = -b g with a diode, which holds the clamp node v at min(gn, k Y)), the multiplier stage (AD633
and its scaling amplifier) and the processor summer, for one design. ``circuit.hardware.schematic`` draws the overview (the block diagram of Fig. 1).
"""

from __future__ import annotations

from pathlib import Path

from circuit.hardware.components import Design, _si, clamp_resistor, processor_scales
from circuit.hardware.parts import AD633, CLAMP_CAPACITANCE, DIODE, OPA4192

STAGES = ("integrator", "inverter", "clamp", "multiplier", "summer")


def _opamp(d, elm, label: str):
    return d.add(elm.Opamp(leads=True).label(label, loc="center", fontsize=9))


def draw_stage(design: Design, stage: str):
    """One stage as a schemdraw Drawing."""
    import schemdraw
    import schemdraw.elements as elm

    if stage not in STAGES:
        raise ValueError(f"stage: expected one of {STAGES}, got {stage!r}")
    r0 = _si(design.r0, "ohm")
    d = schemdraw.Drawing(show=False)
    d.config(fontsize=10, unit=2.5)
    op = _opamp(d, elm, OPA4192.part.removesuffix("IDR"))
    if stage == "clamp":
        _draw_clamp(d, elm, op, design)
        return d
    d.add(elm.Line().left(0.3).at(op.in2))  # the + input grounded, clear of the inputs' wire
    d.add(elm.Line().down(0.5))
    d.add(elm.Ground())
    d.add(elm.Line().left(0.75).at(op.in1))
    node = d.here
    if stage == "integrator":
        d.add(elm.Resistor().left().label(f"R0/|c| ({r0} for |c| = 1)", fontsize=9))
        d.add(elm.Dot(open=True).label("inputs c s", loc="left"))
        d.add(elm.Line().up(1.5).at(node))
        d.add(elm.Capacitor().right().tox(op.out).label(f"C = {_si(design.capacitor, 'F')} C0G"))
        d.add(elm.Line().toy(op.out))
        d.add(elm.Dot(open=True).at(op.out).label("state x, y or z", loc="right"))
    elif stage == "inverter":
        d.add(elm.Resistor().left().label(r0))
        d.add(elm.Dot(open=True).label("s", loc="left"))
        d.add(elm.Line().up(1.5).at(node))
        d.add(elm.Resistor().right().tox(op.out).label(r0))
        d.add(elm.Line().toy(op.out))
        d.add(elm.Dot(open=True).at(op.out).label("-s", loc="right"))
    elif stage == "multiplier":
        gains = [s for s in processor_scales(design) if "Vm" in s.input][:1]
        gain = abs(gains[0].gain) if gains else 1.0
        d.add(elm.Resistor().left().label(f"{_si(design.r0 / gain, 'ohm')} (gain {gain:.3g})"))
        d.add(
            elm.Ic(
                pins=[elm.IcPin("X1", side="left"), elm.IcPin("Y1", side="left"), elm.IcPin("W", side="right")],
                edgepadW=0.5,
                pinspacing=1,
            )
            .anchor("W")
            .label(f"{AD633.part}\nXY/10 V", fontsize=8)
        )
        d.add(elm.Line().up(1.5).at(node))
        d.add(elm.Resistor().right().tox(op.out).label(r0))
        d.add(elm.Line().toy(op.out))
        d.add(elm.Dot(open=True).at(op.out).label("-gain W", loc="right"))
    else:
        d.add(elm.Resistor().left().label(f"R0/|k| per term ({r0} for |k| = 1)", fontsize=9))
        d.add(elm.Dot(open=True).label("terms k v", loc="left"))
        d.add(elm.Line().up(1.5).at(node))
        d.add(elm.Resistor().right().tox(op.out).label(f"Rf {r0}"))
        d.add(elm.Line().toy(op.out))
        d.add(elm.Dot(open=True).at(op.out).label("-sum k v", loc="right"))
    return d


def _draw_clamp(d, elm, op, design: Design) -> None:
    """The y clamp: + input gn = -b g, - input and the diode's anode at v, cathode at the output,
    the capacitor across the diode; Rs from Y and int_y's R0 meet at v."""
    d.add(elm.Line().left(0.75).at(op.in2))
    d.add(elm.Dot(open=True).label("gn = -b g", loc="left"))
    d.add(elm.Line().left(0.3).at(op.in1))
    d.add(elm.Line().up(1.5))
    clamp_node = d.here
    diode = d.add(elm.Diode().right().tox(op.out).label(f"D {DIODE.part.split(',')[0]}", loc="bottom"))
    d.add(elm.Line().toy(op.out))
    d.add(elm.Line().up(1.25).at(clamp_node))
    d.add(elm.Dot())
    across = d.here
    d.add(elm.Capacitor().right().tox(op.out).label(f"CD {_si(CLAMP_CAPACITANCE, 'F')} C0G", loc="bottom"))
    d.add(elm.Line().toy(diode.end))
    d.add(elm.Line().up(1.25).at(across))
    d.add(elm.Dot().label("v = min(gn, k Y)", loc="top", ofst=0.45))
    top = d.here
    d.add(elm.Resistor().left().label(f"Rs {_si(clamp_resistor(design), 'ohm')}", loc="bottom"))
    d.add(elm.Dot(open=True).label("Y", loc="left"))
    d.add(elm.Resistor().right().at(top).label(f"R0 {_si(design.r0, 'ohm')}", loc="bottom"))
    d.add(elm.Dot(open=True).label("int_y input", loc="right"))


def write_stage_drawings(design: Design, folder) -> list[Path]:
    """One SVG per stage type into ``folder``; returns the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for stage in STAGES:
        path = folder / f"stage_{stage}.svg"
        draw_stage(design, stage).save(str(path))
        paths.append(path)
    return paths
