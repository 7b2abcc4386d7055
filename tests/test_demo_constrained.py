"""The teaching demo and the step-by-step derivations for a closed chain: the four-bar and form (10.40).

``eombench demo --robot fourbar`` shows each method's own multiplier term, one canonical form with the
constraint Jacobian ``J``, the multipliers at a consistent state beside Pinocchio's and MuJoCo's, and the
mechanism moving (inline SVG: a strip of frames and an SMIL animation).  A method whose multiplier term is
wrong (its cut reactions flipped) must make the demo's verdict FAILED.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pytest
import sympy as sp
from typer.testing import CliRunner

from eombench.benchmarks.cli.app import app
from eombench.reports import demo as demo_module
from eombench.reports import explain
from eombench.robots.catalogue import get_robot

METHODS = ("general_laws", "dalembert", "lagrange", "newton_euler")


@pytest.fixture(scope="module")
def fourbar():
    return get_robot("fourbar")


@pytest.fixture(scope="module")
def built(fourbar, tmp_path_factory):
    """The four-bar demo, built once (~30 s), and the files it writes."""
    result = demo_module.build(fourbar)
    out = tmp_path_factory.mktemp("demo-fourbar")
    return result, demo_module.write_demo(result, out)


def test_the_fourbar_demo_builds_and_its_summary_says_the_four_methods_agree_with_10_40(built):
    demo, written = built
    assert demo.ok, demo.failures
    assert demo.constrained and demo.form == "(10.40)"
    summary = demo_module.summary_text(demo)
    assert "one form (10.40)" in summary.splitlines()[0]
    assert "verdict: the four methods reduce to the same form (10.40)" in summary
    # the symbolic identity covers J, and the verify summary has the constrained rows
    assert all(demo.symbolic_equal.values()) and len(demo.symbolic_equal) == 3
    assert {"a", "Q", "J", "λ_ν ∂f^ν/∂q^γ"} <= {q.label for q in demo.canonical.quantities}
    assert "(a, Γ, Q and J): general_laws = dalembert yes" in summary
    assert "(10.40) at 5 consistent states" in summary and "motion under gravity" in summary
    assert re.search(r"newton_euler\s+vs pinocchio\s+q̈ \S+, λ \S+ \(tol 1e-09\) agree", summary)
    assert (written["text"].read_text(encoding="utf-8").strip() == summary.strip())
    page = written["html"].read_text(encoding="utf-8")
    assert "<h1>Four methods, one form (10.40): fourbar (3 coordinates, 2 multipliers, mobility 1)</h1>" in page
    assert "id='verify-constrained'" in page
    assert "(10.40)" in written["md"].read_text(encoding="utf-8").splitlines()[0]
    assert "one form (10.40)" in written["latex"].read_text(encoding="utf-8").splitlines()[0]


def _table(page: str, table_id: str) -> tuple[list[str], dict[str, list[float]]]:
    table = re.search(rf"<table id='{table_id}'>(.*?)</table>", page, re.S).group(1)
    head = re.findall(r"<th>([^<]*)</th>", table.split("</tr>")[0])[1:]
    rows = {}
    for row in re.findall(r"<tr class='lam'>(.*?)</tr>", table, re.S):
        label = re.search(r"\((cut\.[xyz])\)", row).group(1)
        rows[label] = [float(x) for x in re.findall(r"<td class='num'>([^<]+)</td>", row)]
    return head, rows


def test_the_multiplier_section_explains_lambda_and_matches_pinocchio_to_1e_9(built):
    demo, written = built
    page = written["html"].read_text(encoding="utf-8")
    assert "3. The multipliers: the reaction at the cut</h2>" in page
    rows = demo.multipliers["rows"]
    assert [r["label"] for r in rows] == ["cut.x", "cut.y"]
    for row, axis in zip(rows, "xy"):                      # from the constraint data: which bodies, which way
        assert row["text"].startswith(f"the {axis}-component (world axes) of the force that the rocker exerts on the "
                                      "coupler at the cut point P")
        assert row["text"] in demo_module.summary_text(demo)
    assert "force that the rocker exerts on the coupler" in page
    # the numbers on the page: every method's λ beside Pinocchio's, to 1e-9
    head, values = _table(page, "multiplier-values")
    assert head == [*METHODS, "pinocchio", "mujoco"], head
    assert list(values) == [r["label"] for r in rows]              # one table row per λ_ν, each by its own label
    pinocchio = head.index("pinocchio")
    for label, cells in values.items():
        for m in METHODS:
            got, want = cells[head.index(m)], cells[pinocchio]
            assert abs(got - want) <= 1e-9 * max(1.0, abs(want)), (label, m, got, want)
    # and in full precision
    ref = demo.multipliers["engines"]["pinocchio"]
    assert ref["status"] == "ok"
    for m in METHODS:
        lam = demo.multipliers["methods"][m]["lam"]
        assert np.max(np.abs(lam - ref["lam"])) <= 1e-9 * max(1.0, np.max(np.abs(ref["lam"]))), (m, lam, ref["lam"])
    assert demo.multipliers["engines"]["pybullet"]["status"] == "not applicable"
    # physically sensible: the rocker holds the coupler up against gravity
    assert ref["lam"][1] > 0


def test_the_page_draws_the_mechanism_as_a_strip_of_frames_and_an_smil_animation(built):
    demo, written = built
    page = written["html"].read_text(encoding="utf-8")
    strip = re.search(r"<svg id='mechanism-frames'.*?</svg>", page, re.S).group(0)
    animation = re.search(r"<svg id='mechanism-animation'.*?</svg>", page, re.S).group(0)
    assert strip.count("<g class='frame'") == demo_module.STRIP_FRAMES == 8
    assert len(re.findall(r"t = \d\.\d\d s", strip)) == 8
    # an SMIL animation of every link's bars and of the cut point, repeating
    assert animation.count("<animate attributeName='points'") == 3              # crank, coupler, rocker
    assert "class='cut'" in animation and "attributeName='cx'" in animation
    assert "repeatCount='indefinite'" in animation
    # offline and script-free: no scripts, no external references
    assert "<script" not in page and not re.search(r"(?:src|href)=['\"]?https?:", page)
    for svg in (strip, animation, written["animation"].read_text(encoding="utf-8"),
                written["frames"].read_text(encoding="utf-8")):
        ET.fromstring(svg)                                                      # well-formed XML
    mo = demo.motion
    assert mo["view"].startswith("planar: drawn in the x–y plane")
    assert mo["out_and_back"] and 1.0 < mo["period"] < 2.0 * demo_module.MOTION_SECONDS
    assert mo["energy_drift"] < 1e-7 and mo["constraint_drift"] < 1e-7
    # the path is the simulated motion: it closes the loop at every frame
    from eombench.robots.assembly import numerics

    N = numerics(get_robot("fourbar").numeric())
    assert max(np.max(np.abs(N.f(q))) for q in mo["q"]) < 1e-9


def test_the_cut_point_is_drawn_where_link_placements_put_it(built, fourbar):
    """The SVG's first frame: the coupler's far end, from link_placements with floats, is the cut ring."""
    from eombench.robots.assembly import link_placements

    demo, _ = built
    q = demo.motion["q"][0]
    numeric = fourbar.numeric()
    R, p = link_placements(numeric, [float(x) for x in q])[2]
    P = np.array((p + R * sp.Matrix([1.0, 0, 0])).evalf(), dtype=float).ravel()      # l2 = 1 at the defaults
    drawing = demo_module.Drawing(numeric, demo.motion["q"])
    scene = drawing.scene(q)
    assert np.allclose(scene["cuts"][0], P[:2], atol=1e-12)
    assert np.allclose(scene["pivots"][0], [0, 0]) and np.allclose(scene["pivots"][1], [1.0, 0])


def _lam_symbols(value) -> set:
    return {s for s in sp.sympify(value).free_symbols if s.name.startswith("lambda")}


def test_each_method_has_a_step_with_its_own_multiplier_term(built):
    demo, _ = built
    own = {"lagrange": ("f^1", "f^2", "λ_ν f^ν", "∂(λ_ν f^ν)/∂q_1"),
           "general_laws": ("F_c(2)", "M^c_C2", "F_c(3)", "Q^r_1"),
           "dalembert": ("F_c(2)", "∂r_P(2)/∂q_1", "∂r_P(3)/∂q_3", "δA^c_1"),
           "newton_euler": ("f_e(2)", "n_e(2)", "f_e(3)", "τ^c_1")}
    term = {"lagrange": "∂(λ_ν f^ν)/∂q_{}", "general_laws": "Q^r_{}", "dalembert": "δA^c_{}", "newton_euler": "τ^c_{}"}
    sign = {"newton_euler": -1}                # the joint forces come out short by the generalized reaction
    for m in METHODS:
        d = demo.derivations[m]
        steps = [s for s in d.steps[:-1] if s.equations == "(10.40)"]
        assert len(steps) == 1, (m, [s.title for s in d.steps])
        quantities = {q.label: q.value for q in steps[0].quantities}
        assert set(own[m]) <= set(quantities), (m, list(quantities))
        assert all(_lam_symbols(v) for k, v in quantities.items() if not k.startswith(("f^", "∂r_P"))), m
        # the method's own multiplier term is λ_ν ∂f^ν/∂q^γ of its canonical form (10.40)
        last = d.steps[-1]
        assert last.title == "The form (10.40)" and last.equations == "(10.40)"
        canonical = {q.label: q.value for q in last.quantities}
        reaction = canonical["λ_ν ∂f^ν/∂q^γ"]
        for g in range(3):
            assert sp.simplify(sign.get(m, 1) * quantities[term[m].format(g + 1)] - reaction[g]) == 0, (m, g)
    # the constraint equations of the four-bar, in the handout's symbols
    lagrange = {q.label: q.value for q in demo.derivations["lagrange"].steps[-3].quantities}
    l0, l1, l2, l3, q1, q2, q3 = sp.symbols("l_0 l_1 l_2 l_3 q_1 q_2 q_3", real=True)
    assert sp.simplify(lagrange["f^1"] - (l1 * sp.cos(q1) + l2 * sp.cos(q1 + q2) - l0 - l3 * sp.cos(q3))) == 0


@pytest.mark.parametrize("fmt, marker, jacobian", [
    ("text", "The cut's reaction as an external load  (10.40)", "   J = "),
    ("md", "### 4. The cut's reaction as an external load (10.40)", "J = \\left["),
    ("latex", r"\paragraph{4. The cut's reaction as an external load (10.40)}", "J &= \\left["),
    ("html", "<h3>4. The cut&#x27;s reaction as an external load", "<i>J</i> =</span>")])
def test_explain_fourbar_newton_euler_in_every_format(built, fmt, marker, jacobian):
    """Every format of ``eombench explain``: the renderers on the derivation, and the command itself once."""
    demo, _ = built
    assert set(explain.FORMATS) == {"text", "md", "html", "latex"}
    text = explain.render(demo.derivations["newton_euler"], fmt)
    assert marker in text, text[:2000]
    assert "The form (10.40)" in text and jacobian in text
    if fmt == "text":
        result = CliRunner().invoke(app, ["explain", "fourbar", "--method", "newton_euler"])
        assert result.exit_code == 0, result.output
        assert marker in result.output and "f_e(2) =" in result.output and "τ^c_1 =" in result.output


def test_the_drawing_detects_a_planar_mechanism_and_projects_a_spatial_one():
    planar = demo_module.Drawing(get_robot("slider_crank").numeric(), np.array([get_robot("slider_crank").assembly]))
    assert planar.view.startswith("planar: drawn in the x–y plane")
    assert len(planar.rails) == 1                         # the slider's rail on the base
    delta = get_robot("delta")
    spatial = demo_module.Drawing(delta, np.array([delta.assembly] * 2))
    assert spatial.view.startswith("spatial: a fixed oblique projection")
    ET.fromstring(spatial.animation(np.array([delta.assembly] * 2), 1.0))
    ET.fromstring(spatial.strip(np.array([0.0, 1.0]), 8))


def _flipped(reactions):
    def cut_reactions(*args, **kwargs):
        return [replace(c, force=-c.force, moment=-c.moment) for c in reactions(*args, **kwargs)]

    return cut_reactions


@pytest.mark.slow      # a second four-bar demo with a wrong method (~26 s): make test-slow
def test_a_method_with_a_wrong_multiplier_term_fails_the_demo(fourbar):
    """D'Alembert with the cut's reaction of the wrong sign: its J differs from the others (symbolically, in
    verify's exact multiplier check and against Pinocchio's λ), and the verdict is FAILED."""
    import eombench.methods.builtin.dalembert as dalembert
    from eombench.methods import kinematics

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(dalembert, "cut_reactions", _flipped(kinematics.cut_reactions))
        broken = demo_module.build(fourbar, methods=["general_laws", "dalembert", "newton_euler"])   # 3 suffice
    assert not broken.ok
    summary = demo_module.summary_text(broken)
    assert "verdict: FAILED" in summary
    assert not broken.symbolic_equal["general_laws = dalembert"]
    assert broken.symbolic_equal["general_laws = newton_euler"]
    assert any("dalembert" in f and "(10.40)" in f for f in broken.failures), broken.failures
    assert not broken.multipliers["ok"]
    assert "<p id='verdict' class='bad'>FAILED" in demo_module.to_html(broken)
    # its own step shows the wrong sign: F_c on the coupler is −λ
    step = next(s for s in broken.derivations["dalembert"].steps if s.equations == "(10.40)")
    force = {q.label: q.value for q in step.quantities}["F_c(2)"]
    assert sp.simplify(force[0] + sp.Symbol("lambda_1", real=True)) == 0
