"""The convergence benchmark's script runs and writes its tables between the document's markers
(no timing is checked: speed is the benchmark's output, not a test)."""

import importlib.util

import numpy as np
from support import ROOT

SPEC = importlib.util.spec_from_file_location("convergence_benchmark", ROOT / "benchmarks" / "convergence_benchmark.py")
bench = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(bench)


def test_one_grasp_row_and_its_table_rows():
    rng = np.random.default_rng(0)
    grasps, drawn = bench.draw_grasps(rng, "pyramid:20", 3, 1)
    assert len(grasps) == 1 and drawn >= 1
    row = bench.grasp_row(*grasps[0])
    for key in ("tuned", "paper", "improved", "momentum", "dual", "dual plain", "core_time", "clarabel_time"):
        assert key in row
    for key in ("ecos_time", "osqp_time", "network_method"):
        assert key in row
    solved, weights, _ = row["network_method"]
    assert weights == "dual" and solved in (True, False)
    cells = {("pyramid:20", 3): ([row], drawn)}
    steps = bench.grasp_table(cells)
    peers = bench.peer_table(cells)
    network = bench.network_method_table(cells)
    # tuned, paper, improved, improved + momentum, dual and dual + momentum; the core in five
    # setups; one network row
    assert len(steps) == 2 + 6 and all(line.count("|") == steps[0].count("|") for line in steps)
    assert len(peers) == 2 + 5 and all(line.count("|") == peers[0].count("|") for line in peers)
    assert len(network) == 2 + 1 and all(line.count("|") == network[0].count("|") for line in network)


def test_tables_replace_what_is_between_the_markers(tmp_path):
    doc = tmp_path / "performance.md"
    doc.write_text(f"# Title\n\nintro\n\n{bench.BEGIN}\nold table\n{bench.END}\n\nafter\n")
    bench.write_tables(doc, "new table")
    text = doc.read_text()
    assert "old table" not in text and "new table" in text
    assert text.startswith("# Title\n\nintro") and text.rstrip().endswith("after")


def test_the_performance_document_holds_the_generated_tables():
    text = (ROOT / "docs" / "performance.md").read_text()
    inner = text.split(bench.BEGIN)[1].split(bench.END)[0]
    assert "### Steps and setup" in inner and "| model | m |" in inner
