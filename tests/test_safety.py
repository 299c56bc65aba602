"""What the sweep of issue 18 found good, kept so: no code that runs data or reaches the network, and frames
that are byte-identical whatever process or thread count draws them."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import sline_widget

PACKAGE = Path(sline_widget.__file__).parent
FORBIDDEN_MODULES = {
    "pickle",
    "cPickle",
    "dill",
    "marshal",
    "shelve",
    "socket",
    "urllib",
    "http",
    "requests",
    "ftplib",
    "smtplib",
    "xmlrpc",
    "subprocess",
}
FORBIDDEN_CALLS = {"eval", "exec", "compile", "__import__"}


def test_no_pickle_eval_or_network_in_the_package():
    found = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            found += [f"{path.name}: import {n}" for n in names if n.split(".")[0] in FORBIDDEN_MODULES]
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in FORBIDDEN_CALLS:
                found.append(f"{path.name}:{node.lineno}: {node.func.id}()")
            if isinstance(node, ast.keyword) and node.arg == "allow_pickle":
                found.append(f"{path.name}:{node.lineno}: allow_pickle")
    assert not found, found


RENDER = """
import hashlib, sys, trimesh, sline_widget as sw
scene = sw.Scene()
scene.add(trimesh.creation.icosphere(3), name="ball", gamma=3.5)
scene.add(trimesh.creation.box().apply_translation((1.2, 0, 0)), name="box", gamma=1.0, opacity=0.5)
print(hashlib.sha256(sw.render(scene, 96, 72).tobytes()).hexdigest())
"""


def test_frames_are_byte_identical_across_processes_and_thread_counts():
    digests = set()
    for threads in ("1", "2", "4"):
        env = {
            **os.environ,
            "LP_NUM_THREADS": threads,
            "OMP_NUM_THREADS": threads,
            "PYTHONPATH": os.pathsep.join([str(PACKAGE.parent), os.environ.get("PYTHONPATH", "")]),
        }
        done = subprocess.run([sys.executable, "-c", RENDER], capture_output=True, text=True, env=env, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        digests.add(done.stdout.split()[-1])
    assert len(digests) == 1, digests
