"""The README's headline table, generated from the pipeline's committed figures (``metrics/`` and
``breakdowns/``) so that it cannot go stale: ``python -m ehil.evaluation.report`` prints it,
``--write README.md`` puts it between the README's markers, ``--check README.md`` fails when the
README's table is not the one the figures give (tests/test_readme.py runs the check).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ehil.evaluation.online import SUITES
from ehil.policy.methods import get_method
from ehil.sim.world import CAMERA_PIPELINE, UNDISTURBED
from ehil.tracking import read_metrics

BEGIN, END = "<!-- results:begin (python -m ehil.evaluation.report --write README.md) -->", "<!-- results:end -->"

# The paper's Table II (100 trials each, 50 seen and 50 unseen) and its Table III, for comparison.
PAPER = {"ehil": {"seen": (48, 50), "unseen": (44, 50), "overall": (92, 100)},
         "bc": {"seen": (35, 50), "unseen": (24, 50), "overall": (59, 100)}}
SUITE_DOCUMENTS = tuple(s for s in SUITES if s != "lambda")  # the suites a method's row reads (lambda: EHIL's ablation)
NAMES = {"ehil": "the paper's EHIL", "bc": "the paper's BC (ResNet)", "ehil_fill_tilt_on": "shipped: fill-paced EHIL",
         "bc_long_horizon": "BC at its best: 1 s horizon (laboratory)", "act": "ACT-style policy (laboratory)"}



def _cell(d: dict | None) -> str:
    if not d:
        return "-"
    lo, hi = d["ci95"]
    return f"{d['successes']}/{d['trials']} = {d['rate']:.2f} [{lo:.2f}, {hi:.2f}]"


def _cases(by_case: dict) -> str:
    cases = {k: v for k, v in by_case.items() if k != "overall" and isinstance(v, dict) and "successes" in v}
    if not cases:
        return "-"
    won, n = sum(v["successes"] for v in cases.values()), sum(v["trials"] for v in cases.values())
    return f"{won}/{n}"


def headline_table(root: Path) -> str:
    """The table: each shipped method's success (seen, unseen, overall: successes/trials = rate
    [95 % interval]), adaptability, manipulability and robustness, beside the paper's figures."""
    root = Path(root)
    online = json.loads((root / "breakdowns" / "online.json").read_text())
    offline = read_metrics("offline", root)["table3"]["test"]
    methods = list(online["success"])
    lab = root / "breakdowns" / "baselines.json"  # the laboratory's baselines, on the same trials (issue 36)
    if lab.is_file():
        baselines = json.loads(lab.read_text())
        order = [r["method"] for r in baselines.get("against_ehil", [])] or list(baselines["success"])
        methods += [m for m in order if m not in methods and m in baselines["success"]]
        for doc in SUITE_DOCUMENTS:  # a suite evaluate_online did not run for a method: the laboratory's
            for m in (m for m in methods if m in baselines.get(doc, {})):
                online.setdefault(doc, {}).setdefault(m, baselines[doc][m])
    drawn = "drawn" in online
    head = ("| method | seen 17-20 | unseen 21-24 | overall | adaptability (Table IV) | goal volumes (Table V) "
            "| camera moved, lighting; camera pipeline: MJPEG, exposure, noise, late frame |" + (" drawn scenes (report draw) |" if drawn else ""))
    rows = [head, "|" + "---|" * (8 if drawn else 7)]
    for m in methods:
        s = online["success"][m]
        adapt = _cases(online.get("adaptability", {}).get(m, {}))
        manip = online.get("manipulability", {}).get(m)
        goal = _cases(manip) if manip else "-"
        if not get_method(m).takes_goal:  # no goal input: it fills up whatever the goal
            goal = f"takes none ({goal} by chance)" if manip else "takes none"
        rob = online.get("robustness", {}).get(m, {})
        robust = ", ".join(_cases({k: rob[k]}) for k in ("camera_shift", "lighting") if k in rob) or "-"
        pipe = ", ".join(_cases({k: rob[k]}) for k in CAMERA_PIPELINE if k in rob)
        if pipe:
            undisturbed = rob.get(UNDISTURBED)
            robust += f"; camera pipeline {pipe}" + (f" (undisturbed {_cases({UNDISTURBED: undisturbed})})"
                                                     if undisturbed else "")
        rows.append(f"| {NAMES.get(m, m)} | {_cell(s['seen'])} | {_cell(s['unseen'])} | {_cell(s['overall'])} "
                    f"| {adapt} | {goal} | {robust} |" + (f" {_cell(online['drawn'].get(m, {}).get('overall'))} |"
                                                           if drawn else ""))
    for m, p in PAPER.items():
        cell = lambda k: f"{p[k][0]}/{p[k][1]} = {p[k][0] / p[k][1]:.2f}"  # noqa: E731
        rows.append(f"| paper: {NAMES[m].removeprefix('the paper' + chr(39) + 's ')} (its rig) | {cell('seen')} "
                    f"| {cell('unseen')} | {cell('overall')} | | | |" + (" |" if drawn else ""))
    trials = online["success"][methods[0]]["overall"]["trials"]
    note = (f"\nClosed loop in the pouring world, every method on the same {trials} success trials (95 % Wilson "
            f"intervals). Table III on the test split: F1 {100 * offline['hierarchy1_accuracy']:.1f} % (paper: "
            f"more than 98 %), F2 {100 * offline['hierarchy2_accuracy']:.1f} % (paper 91.09 %).")
    if drawn:
        n = online["drawn"][methods[0]]["overall"]["trials"]
        note += (f" Drawn scenes: {n} trials of the report draw, scenes drawn from stated ranges that no design "
                 "step saw (docs/world.md).")
    if lab.is_file():
        note += (" The rows evaluate_online does not run (BC at its honest best, the ACT-style policy, "
                 "BC's adaptability) are the laboratory's stage baselines, on the same trials (docs/baselines.md).")
    return "\n".join(rows) + "\n" + note


def splice(text: str, table: str, where: str = "README.md") -> str:
    """``text`` with the part between the markers replaced by ``table``."""
    if BEGIN not in text or END not in text:
        raise ValueError(f"{where}: no results markers ({BEGIN} ... {END})")
    a, b = text.index(BEGIN) + len(BEGIN), text.index(END)
    return text[:a] + "\n" + table + "\n" + text[b:]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("."), help="the project (metrics/, breakdowns/)")
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--write", type=Path, help="put the table into this file, between its markers")
    group.add_argument("--check", type=Path, help="exit 1 if this file's table is not the generated one")
    args = ap.parse_args(argv)
    table = headline_table(args.root)
    if args.write:
        args.write.write_text(splice(args.write.read_text(), table, str(args.write)))
        print(f"wrote the results table into {args.write}")
    elif args.check:
        text = args.check.read_text()
        if splice(text, table, str(args.check)) != text:
            print(f"{args.check}: its results table is not what metrics/ and breakdowns/ give; run "
                  f"python -m ehil.evaluation.report --write {args.check}", file=sys.stderr)
            return 1
        print(f"{args.check}: the results table matches the figures")
    else:
        print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
