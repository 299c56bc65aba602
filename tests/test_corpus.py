"""The hostile-input corpus of `corpus_cases.py`, each case in a child process (batched: a process per few
dozen cases, since each imports the package), so a crash in a reader fails its cases, not the suite."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import sline_widget

sys.path.insert(0, str(Path(__file__).parent))
from corpus_cases import CASES

BATCH = 40  # cases per child process: a child costs about a second of imports


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    """{case id: outcome dict} of every case, or a note of how its child process ended for the ones it did not
    report (a crash)."""
    folder = tmp_path_factory.mktemp("corpus")
    ids = [c[0] for c in CASES]
    # the children import the package this process imports
    package_root = str(Path(sline_widget.__file__).parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([package_root, os.environ.get("PYTHONPATH", "")])}
    results = {}
    for start in range(0, len(ids), BATCH):
        batch = ids[start : start + BATCH]
        done = subprocess.run(
            [sys.executable, str(Path(__file__).parent / "corpus_cases.py"), str(folder), *batch],
            capture_output=True,
            text=True,
            errors="replace",
            env=env,
            timeout=600,
        )
        for line in done.stdout.splitlines():
            if line.startswith("{"):
                r = json.loads(line)
                results[r["id"]] = r
        for id_ in batch:
            results.setdefault(
                id_,
                {
                    "crashed": f"the child process ended with code {done.returncode} before it "
                    f"reported; its last error output: {done.stderr[-2000:]}"
                },
            )
    return results


def test_the_corpus_is_broad():
    kinds = {c[0].split("-")[0] for c in CASES}
    assert len(CASES) >= 150 and {"empty", "random", "half", "scene", "message", "trait"} <= kinds


@pytest.mark.parametrize("id_, exception, pattern", [c[:1] + c[2:] for c in CASES], ids=[c[0] for c in CASES])
def test_case(outcomes, id_, exception, pattern):
    outcome = outcomes[id_]
    assert "crashed" not in outcome, outcome.get("crashed")
    assert outcome["type"] == exception, f"{id_}: expected {exception}, got {outcome['type']}: {outcome['message']}"
    assert re.search(pattern, outcome["message"]), f"{id_}: {outcome['message']!r} does not match {pattern!r}"
    assert outcome["unchanged"], f"{id_}: the scene changed"
    assert "Traceback" not in outcome["message"]
