"""``eombench demo`` writes ``demo.ipynb``, the teaching demonstration made live through the Python API; executed here
by nbclient on an IPython kernel of this Python (a kernel spec given to it explicitly, so no user-level install of a
kernel is needed), it raises nothing and shows what the page shows: each method's steps (MathML), the form (10.9) as
LaTeX, the verification and the engines as tables, the mechanism animated (matplotlib's ``to_jshtml``)."""

from __future__ import annotations

import json
import sys

import pytest

nbformat = pytest.importorskip("nbformat", reason="the notebook extra (make setup installs it)")
nbclient = pytest.importorskip("nbclient", reason="the notebook extra (make setup installs it)")
from jupyter_client.kernelspec import KernelSpecManager  # noqa: E402 - after the extra is known to be there
from jupyter_client.manager import KernelManager  # noqa: E402

KERNEL = "eombench-test-python"


def kernel_manager(folder) -> KernelManager:
    """A kernel manager for an IPython kernel of this very Python: its spec written into ``folder`` and found there
    alone, whatever kernels the user has (or has not) installed."""
    spec = folder / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "eombench test (this Python)", "language": "python"}))
    return KernelManager(kernel_name=KERNEL, kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(folder)]))


def outputs(cell, mime: str) -> str:
    return "".join(o.get("data", {}).get(mime, "") for o in cell.get("outputs", []))


def test_the_demo_notebook_runs_and_shows_the_derivation_the_form_the_check_and_the_motion(planar_2r_demo,
                                                                                           tmp_path):
    done, folder = planar_2r_demo
    assert done.returncode == 0, done.stderr
    path = folder / "demo.ipynb"
    assert f"notebook: {path}" in done.stdout
    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    assert all(not c.get("outputs") for c in notebook.cells if c.cell_type == "code")      # written unexecuted
    client = nbclient.NotebookClient(notebook, km=kernel_manager(tmp_path / "kernels"), timeout=900,
                                     resources={"metadata": {"path": str(folder)}})
    client.execute()                                       # raises CellExecutionError on any error
    code = [c for c in notebook.cells if c.cell_type == "code"]
    errors = [o for c in code for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert errors == []
    explained = [c for c in code if c.source.startswith("eombench.explain(")]
    assert [c.source for c in explained] == [f"eombench.explain(robot, {m!r})" for m in
                                             ("general_laws", "dalembert", "lagrange", "newton_euler")]
    assert all("<math" in outputs(c, "text/html") and "(10.9)" in outputs(c, "text/html") for c in explained)
    (form,) = [c for c in code if c.source.endswith("arm = forms[methods[0]]\narm")]
    latex = outputs(form, "text/latex")
    assert latex.startswith("$$\\begin{aligned}") and latex.count("&=") == 2 and "\\ddot{q}_{1}" in latex
    (same,) = [c for c in code if "def same(f, g)" in c.source]
    assert outputs(same, "text/plain").count("True") == 3 and "False" not in outputs(same, "text/plain")
    (check,) = [c for c in code if c.source.startswith("check = eombench.verify(")]
    assert "all checks hold" in outputs(check, "text/html") and outputs(check, "text/html").count("<table") == 3
    (engines,) = [c for c in code if c.source == "check.engines"]
    assert all(name in outputs(engines, "text/html") for name in ("pinocchio", "mujoco", "pybullet"))
    (motion,) = [c for c in code if "to_jshtml()" in c.source]
    player = outputs(motion, "text/html")
    assert "<script" in player and player.count("data:image/png;base64") >= 40     # the frames of the animation
