"""The verdict on a cell: its values against the reference's (which entry, which state, both numbers), and beside the
engines'; a short fingerprint of every result to compare any two cells."""

from __future__ import annotations

import numpy as np

from eombench import notation
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.reduction import Canonical

REFERENCE = ("newton_euler", "sympy")


def entry_label(name: str, indices) -> str:
    """The entry of ``a``, ``gamma``, ``Q``, ``M``, ``h`` or ``g`` at the 0-based ``indices`` of its array, in the
    handout's notation from 1 (``a_12``, ``Γ_12,1``, ``M_21``: row γ, column α of ``M``)."""
    indices = tuple(int(k) for k in indices)
    if name == "gamma":
        return notation.label("Γ", indices[:2], indices[2:])
    if name == "Y":
        return notation.label("Y", indices[:1], indices[1:])
    return notation.label(name, indices)


DEFAULT_TOL = 1e-8


def compare_values(values: dict, reference: dict) -> tuple[float, str]:
    """Largest relative difference of ``a``, ``Γ^s``, ``Q`` (each scaled by its own size) and the
    entry where it is largest."""
    worst, where = 0.0, ""
    for name in ("a", "gamma", "Q"):
        x, y = np.asarray(values[name], dtype=float), np.asarray(reference[name], dtype=float)
        if x.shape != y.shape:
            return float("inf"), f"{name} has shape {x.shape}, the reference {y.shape}"
        d = relative_difference(x, y)
        if d > worst:
            worst = d
            k = np.unravel_index(int(np.argmax(np.abs(x - y))), x.shape)
            where = f"{entry_label(name, k[1:])} at state {k[0]}: {x[k]:.17g}, reference {y[k]:.17g}"
    return worst, where


def engine_terms(values: dict, qd) -> dict:
    """``M``, ``h = C q̇`` and ``g`` at each state of a cell's values (:meth:`Canonical.engine_terms`)."""
    return Canonical(a=values["a"], gamma=values["gamma"], Q=values["Q"]).engine_terms(qd)


FINGERPRINT_SEED = 11


def fingerprint(values: dict, qd=None) -> list[float]:
    """A short projection of a result, the same for every cell of a robot, to compare any two cells
    (reports' method × method matrix): at each state ``a·w``, ``h(q̇)`` and ``Q`` — from ``a``, ``Γ``, ``Q`` at
    the rates ``qd`` (the canonical target; with the joints' friction ``D`` at those rates where the values carry
    it), or from ``M``, ``h``, ``g`` formed at those rates (``mhg``)."""
    terms = engine_terms(values, qd) if qd is not None else {k: np.asarray(values[k], dtype=float) for k in "Mhg"}
    if qd is not None and "D" in values:      # the joints' friction at those rates: h = C q̇ + D, as the mhg target's
        terms["h"] = terms["h"] + np.asarray(values["D"], dtype=float)
    n = terms["g"].shape[1]
    w = np.random.default_rng(FINGERPRINT_SEED).uniform(0.5, 1.5, n)
    return np.concatenate([terms["M"] @ w, terms["h"], -terms["g"]], axis=1).ravel().tolist()


def versus_engines(values: dict, reference: dict) -> dict:
    """``vs_<engine>``: largest relative difference of ``M``, ``h``, ``g`` from each engine."""
    if not reference.get("engines"):
        return {}
    ours = engine_terms(values, reference["qd"])
    return {f"vs_{name}": max(relative_difference(ours[k], np.asarray(theirs[k], dtype=float)) for k in ("M", "h", "g"))
            for name, theirs in reference["engines"].items()}


def judge(result: dict, reference: dict | None, tol: float) -> dict:
    """The row's check fields: ``check_status`` (``ok``, ``failed``, ``timeout``, ``memory``, ``error``,
    ``skipped``), ``equivalent``, ``max_rel_error``, ``check`` (what failed, by entry), and beside them
    ``vs_<engine>`` and the ``fingerprint`` (not part of the verdict)."""
    if result.get("status") != "ok":
        return {"check_status": "skipped", "equivalent": None, "max_rel_error": None, "check": ""}
    if result.get("check_status") in ("timeout", "memory", "error"):
        return {"check_status": result["check_status"], "equivalent": None, "max_rel_error": None,
                "check": result.get("check") or result.get("check_error", "")}
    extra = {}
    values = result.get("values", {})
    if reference is not None and reference.get("status") == "ok":
        if "regressor" in values:
            extra = {**versus_engines_regressor(values["regressor"], reference),
                     "fingerprint": regressor_fingerprint(values["regressor"])}
        elif "tau" in values:
            extra = versus_engines_tau(values["tau"], reference)
        elif "mhg" in values:
            extra = {**versus_engines_mhg(values["mhg"], reference), "fingerprint": fingerprint(values["mhg"])}
        elif values.get("residuals") is not None and "qd" in reference:
            extra = {**versus_engines(values["residuals"], reference),
                     "fingerprint": fingerprint(values["residuals"], reference["qd"])}
    if reference is not None and reference.get("status") == "ok" and values.get("qdd") is not None:
        extra.update(versus_engines_qdd(values["qdd"], reference))
    verdict = _verdict(result, reference, tol)
    status = {True: "ok", False: "failed"}.get(verdict["equivalent"], "skipped")
    return {"check_status": status, **verdict, **extra}


def compare_mhg(values: dict, reference: dict) -> tuple[float, str]:
    """Largest relative difference of ``M``, ``h``, ``g`` (each scaled by its own size) and where it is."""
    worst, where = 0.0, ""
    for name in ("M", "h", "g"):
        x, y = np.asarray(values[name], dtype=float), np.asarray(reference[name], dtype=float)
        if x.shape != y.shape:
            return float("inf"), f"{name} has shape {x.shape}, the reference {y.shape}"
        d = relative_difference(x, y)
        if d > worst:
            k = np.unravel_index(int(np.argmax(np.abs(x - y))), x.shape)
            worst, where = d, f"{entry_label(name, k[1:])} at state {k[0]}: {x[k]:.17g}, reference {y[k]:.17g}"
    return worst, where


def versus_engines_mhg(values: dict, reference: dict) -> dict:
    """``vs_<engine>``: largest relative difference of ``M``, ``h``, ``g`` from each engine's."""
    return {f"vs_{name}": compare_mhg(values, theirs)[0] for name, theirs in reference.get("engines", {}).items()}


def compare_regressor(values, reference) -> tuple[float, str]:
    """Largest relative difference of ``Y[s, γ, j]`` from the reference's, and where it is largest (``Y_γ,j`` from
    1: row ``γ``, column ``j`` of ``π``)."""
    x, y = np.asarray(values, dtype=float), np.asarray(reference, dtype=float)
    if x.shape != y.shape:
        return float("inf"), f"Y has shape {x.shape}, the reference {y.shape}"
    d = relative_difference(x, y)
    k = np.unravel_index(int(np.argmax(np.abs(x - y))), x.shape) if x.size else (0, 0, 0)
    return d, (f"{entry_label('Y', k[1:])} at state {k[0]}: {x[k]:.17g}, reference {y[k]:.17g}" if x.size else "")


def versus_engines_regressor(Y, reference: dict) -> dict:
    """``vs_<engine>``: largest relative difference of the regressor from each engine's (Pinocchio's)."""
    return {f"vs_{name}": compare_regressor(Y, theirs["regressor"])[0]
            for name, theirs in reference.get("engines", {}).items() if "regressor" in theirs}


def regressor_fingerprint(Y) -> list[float]:
    """A short projection of a regressor, the same for every cell of a robot: ``Y π_w`` at each state for fixed
    random parameters ``π_w`` (the reports' method × method matrix)."""
    Y = np.asarray(Y, dtype=float)
    w = np.random.default_rng(FINGERPRINT_SEED).uniform(0.5, 1.5, Y.shape[-1])
    return (Y @ w).ravel().tolist()


def versus_engines_qdd(qdd, reference: dict) -> dict:
    """``qdd_vs_<engine>``: largest relative difference of the constrained accelerations (10.40) from each
    engine's constrained dynamics (Pinocchio: hard constraints, part of the verdict; MuJoCo: soft, beside)."""
    ours = np.asarray(qdd, dtype=float)
    return {f"qdd_vs_{name}": relative_difference(ours, np.asarray(theirs["qdd"], dtype=float))
            for name, theirs in reference.get("engines", {}).items() if theirs.get("qdd") is not None}


def versus_engines_tau(tau, reference: dict) -> dict:
    """``vs_<engine>``: largest relative difference of the inverse dynamics from each engine's."""
    ours = np.asarray(tau, dtype=float)
    return {f"vs_{name}": relative_difference(ours, np.asarray(theirs["tau"], dtype=float))
            for name, theirs in reference.get("engines", {}).items() if "tau" in theirs}


def _verdict(result: dict, reference: dict | None, tol: float) -> dict:
    if not result.get("reduced", False):
        return {"equivalent": False, "max_rel_error": None,
                "check": f"does not reduce to form (10.9): {result.get('check', '')}"}
    if result.get("linear") is False:              # the regressor target: τ − Y π ≢ 0
        return {"equivalent": False, "max_rel_error": None,
                "check": f"its regressor is not that of its equations: {result.get('check', '')}"}
    if reference is None or reference.get("status") != "ok":
        why = reference.get("error", "") if reference else ""
        return {"equivalent": None, "max_rel_error": None,
                "check": f"no reference ({reference_name(result.get('target', 'canonical'))}) to compare with"
                         f"{': ' + why if why else ''}"}
    worst, check = 0.0, ""
    for source, values in result.get("values", {}).items():
        if source == "qdd":                   # (10.40) at consistent states, against Pinocchio's constrained q̈
            theirs = reference["values"].get("qdd")
            if theirs is None:
                return {"equivalent": None, "max_rel_error": None,
                        "check": "no reference for the constrained accelerations (Pinocchio could not take the "
                                 "robot's constraints)"}
            d, where = compare_tau(values, theirs, "q̈")
            label = "its constrained accelerations (KKT of (10.40)) against Pinocchio's constraint dynamics"
        elif source == "regressor":
            d, where = compare_regressor(values, reference["values"]["regressor"])
            label = f"its regressor against {reference_name('regressor')}"
        elif source == "tau":
            d, where = compare_tau(values, reference["values"]["tau"])
            label = f"its inverse dynamics against {reference.get('reference', 'the reference')}"
        elif source == "mhg":
            d, where = compare_mhg(values, reference["values"]["mhg"])
            label = f"its M, h, g against {reference.get('reference', 'the reference')}'s"
        else:
            d, where = compare_values(values, reference["values"])
            label = "its canonical form" if source == "canonical" else "its residuals"
        if d > worst:
            worst, check = d, f"{label}: {where}"
    ok = worst <= tol
    return {"equivalent": bool(ok), "max_rel_error": worst,
            "check": "" if ok else f"differs from the reference by {worst:.3g} > tol {tol:g}; {check}"}


def reference_differences(reference: dict) -> dict:
    """``vs_<engine>`` of a reference itself: its values against each engine's (what ``bench`` prints as each
    reference is formed)."""
    values = reference["values"]
    if "regressor" in values:
        return versus_engines_regressor(values["regressor"], reference)
    if "tau" in values:
        return versus_engines_tau(values["tau"], reference)
    if "mhg" in values:
        return versus_engines_mhg(values["mhg"], reference)
    return versus_engines(values, reference)


def reference_name(target: str) -> str:
    return {"tau": "Pinocchio's inverse dynamics", "mhg": "Pinocchio's M, h, g",
            "regressor": "Pinocchio's computeJointTorqueRegressor"}.get(
        target, f"{REFERENCE[0]} on {REFERENCE[1]}")


def compare_tau(tau, reference, label: str = "τ") -> tuple[float, str]:
    """Largest relative difference of ``τ[s, γ]`` (or another per-state vector, ``label``) from the
    reference's, and where it is largest."""
    x, y = np.asarray(tau, dtype=float), np.asarray(reference, dtype=float)
    if x.shape != y.shape:
        return float("inf"), f"{label} has shape {x.shape}, the reference {y.shape}"
    d = relative_difference(x, y)
    s, g = np.unravel_index(int(np.argmax(np.abs(x - y))), x.shape)
    return d, f"{notation.label(label, (g,))} at state {s}: {x[s, g]:.17g}, reference {y[s, g]:.17g}"


__all__ = ["DEFAULT_TOL", "REFERENCE", "compare_mhg", "compare_regressor", "compare_tau", "compare_values",
           "engine_terms", "fingerprint", "judge", "reference_differences", "reference_name", "regressor_fingerprint",
           "versus_engines", "versus_engines_mhg", "versus_engines_qdd", "versus_engines_regressor",
           "versus_engines_tau"]
