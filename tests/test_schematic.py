"""The Fig. 1 drawing comes from the simulated diagram: its blocks, sizes and wiring."""

import re

import numpy as np
import pytest

from circuit.blocks import Diagram, Integrator, Source, Summer
from circuit.diagram import FIG1_BLOCKS, fig1_diagram
from circuit.hardware.schematic import fig1_title, save
from circuit.problem import Contact, GraspProblem, paper_example


def svg_texts(path):
    return [re.sub(r"<[^>]+>", "", t) for t in re.findall(r"<text[^>]*>(.*?)</text>", path.read_text(), re.S)]


def test_every_block_is_drawn_with_its_size(tmp_path):
    p = paper_example()
    diagram = fig1_diagram(p, lam=1000.0)
    path = tmp_path / "fig1.svg"
    save(diagram, path, fig1_title(p, 1000.0))
    texts = svg_texts(path)
    for name in FIG1_BLOCKS:
        assert name in texts
        assert diagram.blocks[name].description in texts
    assert "9 integrators, gain 1000 1/s" in texts  # int_x for m = 3
    # the states fed back by name: x into Q, G, g and grad_g; y into grad_g, sum_y; -y into sum_dy; z into G_T
    assert texts.count("x") >= 4 + 1 and "-y" in texts and texts.count("z") >= 1 + 1


def test_the_drawing_follows_the_number_of_contacts(tmp_path):
    rng = np.random.default_rng(2)
    contacts = tuple(Contact.make(rng.normal(size=3), rng.normal(size=3), 0.5) for _ in range(5))
    p = GraspProblem(contacts, np.zeros(6))
    path = tmp_path / "fig1_m5.svg"
    save(fig1_diagram(p, lam=10.0), path, fig1_title(p, 10.0))
    texts = svg_texts(path)
    assert "15 integrators, gain 10 1/s" in texts and "5 processors g_i(x), 1 output(s) each" in texts
    assert any("m = 5 contacts" in t and "26 integrators" in t for t in texts)  # 4m + 6


def test_svg_is_reproducible_and_png_is_written(tmp_path):
    diagram = fig1_diagram(paper_example())
    a, b = tmp_path / "a.svg", tmp_path / "b.svg"
    save(diagram, a)
    save(diagram, b)
    assert a.read_bytes() == b.read_bytes()
    png = tmp_path / "fig1.png"
    save(diagram, png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="^path:"):
        save(diagram, tmp_path / "fig1.pdf")


def test_a_diagram_other_than_fig1_is_drawn_too(tmp_path):
    blocks = (Integrator("hold", 2, 5.0), Source("ref", 2, [1.0, 2.0]), Summer("err", 2))
    diagram = Diagram(blocks, [("err.in", ("+ref.out", "-hold.out")), ("hold.in", "err.out")])
    path = tmp_path / "small.svg"
    save(diagram, path)
    texts = svg_texts(path)
    assert {"hold", "ref", "err"} <= set(texts)


def test_every_stage_is_drawn_with_its_parts_and_values(tmp_path):
    from circuit.hardware.components import _si, design
    from circuit.hardware.real_grasps import sphere_1kg_4_contacts
    from circuit.hardware.stage_drawings import STAGES, write_stage_drawings

    d = design(sphere_1kg_4_contacts())
    paths = write_stage_drawings(d, tmp_path)
    assert [p.name for p in paths] == [f"stage_{s}.svg" for s in STAGES]
    texts = {p.stem: p.read_text() for p in paths}
    r0 = _si(d.r0, "ohm")
    assert all(r0 in t and "OPA4192" in t for t in texts.values())
    assert _si(d.capacitor, "F") in texts["stage_integrator"]
    assert "BAS116" in texts["stage_clamp"] and "Rs" in texts["stage_clamp"]
    assert "AD633JRZ" in texts["stage_multiplier"]
