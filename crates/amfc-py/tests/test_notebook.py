"""examples/tour.ipynb runs from top to bottom in a kernel of this Python (nbclient), and shows what
it says it shows: the run's metrics table, the figures, the design report, the tuned [pid] block."""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
TOUR = ROOT / "examples" / "tour.ipynb"


def test_the_tour_notebook_runs(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    pytest.importorskip("matplotlib")
    pytest.importorskip("control")
    pytest.importorskip("pandas")
    # A kernel of this interpreter (the venv with amfc installed), whatever kernels the user has.
    spec = tmp_path / "kernels" / "amfc-test"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": "amfc test",
                "language": "python",
            }
        )
    )
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path))
    nb = nbformat.read(TOUR, as_version=4)
    # Stored without outputs: the notebook in the repository is its source.
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")
    client = nbclient.NotebookClient(
        nb, timeout=120, kernel_name="amfc-test", resources={"metadata": {"path": str(TOUR.parent)}}
    )
    client.execute()  # raises CellExecutionError, with the cell and its traceback, on any error
    code = [c for c in nb.cells if c.cell_type == "code"]
    kinds = [{k for o in c.outputs for k in o.get("data", {})} for c in code]
    texts = ["".join(o.get("text", "") for o in c.outputs) for c in code]
    html = ["".join(o.get("data", {}).get("text/html", "") for o in c.outputs) for c in code]
    sources = [c.source for c in code]
    run_cell = next(i for i, s in enumerate(sources) if s.endswith('runs["amfc"]'))
    assert "Run of fig4a by amfc" in html[run_cell]
    assert "image/png" in kinds[sources.index("amfc.plot(runs)")]
    assert "<caption>AMFC design</caption>" in html[sources.index("amfc.design(s)")]
    assert any("[pid]" in t and "259 evaluations" in t for t in texts)
    assert any("margins" in s for s in sources) and "image/png" in kinds[-1]
    for c in code:
        for o in c.outputs:
            assert o.output_type != "error", o
            if o.output_type == "stream" and o.name == "stderr":
                assert "Warning" not in o.text, o.text
