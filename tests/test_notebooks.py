"""The notebooks run top to bottom on a real (smoke) labelled dataset."""

import nbformat
from conftest import ROOT
from nbclient import NotebookClient

from ehil.data.label import label_dataset


def test_explore_dataset_notebook_executes(dataset, tmp_path, monkeypatch):
    lab = tmp_path / "lab"
    label_dataset(dataset, lab, 8, [1, 3, 9, 18], 0.25)
    monkeypatch.setenv("EHIL_DATASET", str(dataset))
    monkeypatch.setenv("EHIL_LABELS", str(lab))
    nb = nbformat.read(ROOT / "notebooks/explore_dataset.ipynb", as_version=4)
    NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") + str(o.get("data", {}).get("text/plain", "")) for o in outputs)
    import json
    import math

    stats = json.loads((lab / "deploy_stats.json").read_text())
    assert f"approaching velocity {math.degrees(stats['omega_approach']):.1f} deg/s" in text
    assert any("image/png" in o.get("data", {}) for o in outputs)
