"""The README is a newcomer's page: short, and its results table is the one the committed figures give."""

import pytest
from conftest import ROOT

from ehil.evaluation.report import BEGIN, END, headline_table, splice


def test_the_readmes_results_table_is_the_one_the_figures_give():
    text = (ROOT / "README.md").read_text()
    assert splice(text, headline_table(ROOT)) == text, "run: python -m ehil.evaluation.report --write README.md"


def test_the_readme_is_short_and_names_the_two_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    ci = (ROOT / ".ci/run").read_text().strip().splitlines()[-1]
    assert ci.split("; ", 1)[1] in text  # .ci/run runs the README's test command
    assert "&& dvc repro" in text and "mlflow ui" in text and "dvc repro research/dvc.yaml" in text


def test_a_table_without_its_markers_is_refused_naming_the_file(tmp_path):
    with pytest.raises(ValueError, match="README.md: no results markers"):
        splice("# no table here\n", "| a |", "README.md")
    assert splice(f"x\n{BEGIN}\nold\n{END}\ny", "new") == f"x\n{BEGIN}\nnew\n{END}\ny"
