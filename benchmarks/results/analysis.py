"""The analysis of a store's rows (pandas): medians per cell, growth fits with their intervals, the peers beside
eombench's methods within a target."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from eombench.benchmarks.results.schema import (
    CELL_COLUMNS,
    CHECK_STOPPED,
    EVALUATION_FILENAME,
    EVALUATION_KEY,
    KILLED,
    PINOCCHIO,
    PREDICTED,
    REFUSED,
    SECONDS,
    TERMS,
)
from eombench.benchmarks.results.store import read_records


def normalized(frame):
    """``frame`` with the columns that older stores lack (``target``: they formed the canonical form;
    ``check_status``: read from ``equivalent``)."""
    frame = frame.copy()
    if "target" not in frame:
        frame["target"] = "canonical"
    frame["target"] = frame["target"].fillna("canonical")
    if "check_status" not in frame:
        frame["check_status"] = None
    derived = frame["equivalent"].map({True: "ok", False: "failed"}) if "equivalent" in frame else None
    if derived is not None:
        frame["check_status"] = frame["check_status"].where(frame["check_status"].notna(), derived)
    for column in ("check_s", "mhg_s", "ops_equations_muls_after_cse", "ops_equations_adds_after_cse"):
        if column not in frame:
            frame[column] = float("nan")
    frame["peer"] = is_peer_row(frame)
    return frame


def is_peer_row(frame):
    """Which rows are a peer's: their ``peer`` column; a store written before it had one had only the
    sympy.physics.mechanics peers (``sympy_kane``, ``sympy_lagrange``)."""
    named = frame["method"].astype(str).str.startswith("sympy_")
    if "peer" not in frame:
        return named
    return frame["peer"].where(frame["peer"].notna(), named).astype(bool)


def latest(frame):
    """The newest row of each cell."""
    frame = normalized(frame)
    return frame.sort_values("finished", kind="stable").groupby(CELL_COLUMNS, as_index=False).tail(1)


def _all_equivalent(rows, tallied: bool = False):
    """Whether every row whose check finished is equivalent (None when no check finished)."""
    status = rows.check_status.astype(str).str.split(" ").str[0] if tallied else rows.check_status
    checked = rows[status.isin(["ok", "failed"])]
    return bool((checked.equivalent == True).all()) if len(checked) else None  # noqa: E712 - None and NaN are not True


def _tally(values) -> str:
    """``ok`` (or one refusal, ``not applicable``, ``unavailable``) when every row has it, else each status with
    its count."""
    counts = values.dropna().value_counts().to_dict()
    if not counts:
        return ""
    if len(counts) == 1 and next(iter(counts)) in ("ok", *REFUSED):
        return next(iter(counts))
    return ", ".join(f"{k} {v}" for k, v in counts.items())


def summary(frame):
    """One row per (robot, method, backend, target): the formation's status and the check's, medians
    over the repetitions, counts; ``floor_ratio``, the median of each repetition's target time over its floor
    (``floor_s``: the backend building the row's final expressions once)."""
    frame = latest(frame)
    rows = []
    for (robot, method, backend, target), g in frame.groupby(["robot", "method", "backend", "target"], sort=False):
        ok = g[g.status == "ok"]
        median = lambda column: ok[column].median() if len(ok) and column in ok else float("nan")  # noqa: E731
        seconds = ok[SECONDS[target]] if SECONDS.get(target) in ok else ok.iloc[0:0, 0]
        rows.append({
            "robot": robot, "dof": int(g.dof.dropna().iloc[0]) if g.dof.notna().any() else None,
            "mobility": (int(g.mobility.dropna().iloc[0]) if "mobility" in g and g.mobility.notna().any()
                         else None),
            "method": method, "backend": backend, "target": target, "peer": bool(g.peer.any()),
            "status": _tally(g.status), "runs": len(ok),
            "terms": next((t for t in g.get("terms", []) if isinstance(t, str) and t), ""),
            "import_s": median("import_s"),
            "seconds": seconds.median() if len(seconds) else float("nan"),
            "floor_s": median("floor_s"),
            "floor_ratio": (seconds / ok.floor_s).median() if len(seconds) and "floor_s" in ok
            and ok.floor_s.notna().any() else float("nan"),
            "seconds_spread": (seconds.max() - seconds.min()) if len(seconds) > 1 else float("nan"),
            "equations_s": median("equations_s"), "canonical_s": median("canonical_s"), "mhg_s": median("mhg_s"),
            "canonical_s_spread": (ok.canonical_s.max() - ok.canonical_s.min()) if len(ok) > 1 else float("nan"),
            "peak_rss_mb": median("peak_rss_mb"),
            "check_status": _tally(ok.check_status), "check_s": median("check_s"),
            "ops_before_cse": median("ops_before_cse"), "ops_after_cse": median("ops_after_cse"),
            **{f"ops_{part}_after_cse": median(f"ops_{part}_after_cse") for part in ("M", "h", "g")},
            "ops_equations_after_cse": median("ops_equations_after_cse"),
            "ops_equations_muls_after_cse": median("ops_equations_muls_after_cse"),
            "ops_equations_adds_after_cse": median("ops_equations_adds_after_cse"),
            "equivalent": _all_equivalent(ok),
            "max_rel_error": ok.max_rel_error.max() if len(ok) else float("nan"),
            "error": next((e for e in g.error if isinstance(e, str) and e), ""),
        })
    return pd.DataFrame(rows)


def peer_comparison(table):
    """For each peer row of a :func:`summary` table (one robot and target): its formation beside the
    fastest and the slowest of eombench's (method, backend) rows of the same target — ``mhg``: their
    ``M, h, g`` (``mhg_s``), ``tau``: their ``τ`` (``equations_s``) —, and the operations after CSE of what
    it formed beside eombench's fewest.  Nothing is compared across targets: a ``canonical`` peer row
    (``not applicable``, or of a store written before the targets were like with like, when peers formed
    their own terms under ``canonical``) has no ratio.  ``faster_than_all``: the peer's time is below
    every eombench row's."""
    rows = []
    if table is None or not len(table):
        return pd.DataFrame(rows)
    peers = table[table.peer]
    for _, p in peers.iterrows():
        ours = table[~table.peer & (table.status == "ok") & (table.target == p.target)
                     & table.seconds.notna()].sort_values("seconds")
        comparable = p.target in ("mhg", "tau") and p.get("terms") in ("", None, TERMS[p.target]) \
            and p.status == "ok" and math.isfinite(p.seconds)
        best = ours.iloc[0] if len(ours) else None
        slowest = ours.iloc[-1] if len(ours) else None
        ops = "ops_after_cse" if p.target == "mhg" else "ops_equations_after_cse"
        fewest = ours[ours[ops].notna()].sort_values(ops) if ops in ours else ours.iloc[0:0]
        fewest = fewest.iloc[0] if len(fewest) else None
        seconds = p.seconds if comparable else float("nan")
        note = p.error if p.status != "ok" else "" if comparable else (
            f"formed {p.get('terms') or 'its own terms'} under the {p.target} target (a store written before the "
            "targets were like with like): no ratio")
        rows.append({
            "robot": p.robot, "target": p.target, "peer": p.method, "backend": p.backend,
            "terms": TERMS.get(p.target, ""), "status": p.status, "seconds": seconds,
            "ours": f"{best.method} on {best.backend}" if best is not None else "",
            "ours_seconds": best.seconds if best is not None else float("nan"),
            "ratio": seconds / best.seconds if best is not None and best.seconds > 0 else float("nan"),
            "slowest": f"{slowest.method} on {slowest.backend}" if slowest is not None else "",
            "slowest_seconds": slowest.seconds if slowest is not None else float("nan"),
            "faster_than_all": bool(best is not None and comparable and seconds < best.seconds),
            "peer_ops": p[ops] if comparable else float("nan"),
            "ours_fewest_ops": fewest[ops] if fewest is not None else float("nan"),
            "ours_fewest": f"{fewest.method} on {fewest.backend}" if fewest is not None else "",
            "error": note,
        })
    return pd.DataFrame(rows)


def at_a_glance(table):
    """What a reader of a report came for, one row per robot and target of a :func:`summary` table: eombench's
    fastest and slowest (method, backend) rows of that target, the slowest's time as a multiple of the fastest's,
    and each peer's time as a multiple of the fastest's (``peers``: ``{peer: (seconds, ratio, status)}``, a peer
    that did not form the target's terms with no ratio).  Rows are compared only within one target."""
    rows = []
    if table is None or not len(table):
        return pd.DataFrame(rows)
    for (robot, target), g in table.groupby(["robot", "target"], sort=False):
        ours = g[~g.peer & (g.status == "ok") & g.seconds.notna()].sort_values("seconds")
        if not len(ours):
            continue
        best, slowest = ours.iloc[0], ours.iloc[-1]
        peers = {}
        for _, c in peer_comparison(g).iterrows():
            if c.status in REFUSED:
                continue
            peers[c.peer] = (c.seconds, c.ratio, c.status)
        rows.append({"robot": robot, "target": target, "terms": TERMS.get(target, target),
                     "fastest": f"{best.method} on {best.backend}", "fastest_seconds": best.seconds,
                     "slowest": f"{slowest.method} on {slowest.backend}", "slowest_seconds": slowest.seconds,
                     "slowest_ratio": slowest.seconds / best.seconds if best.seconds > 0 else float("nan"),
                     "rows": len(ours), "peers": peers})
    return pd.DataFrame(rows)


def formation_seconds(frame):
    """The time each row is ranked by: that of its target's terms
    (:data:`~eombench.benchmarks.results.schema.SECONDS`)."""
    target = frame["target"] if "target" in frame else pd.Series("canonical", index=frame.index)
    out = pd.Series(float("nan"), index=frame.index)
    for name, column in SECONDS.items():
        if column in frame:
            out = out.where(target != name, frame[column])
    return out


@dataclass(frozen=True)
class Growth:
    """A fitted power law ``y ≈ c N^k``: the exponent ``k``, its 95 % confidence interval
    ``[low, high]`` (Student's t on the least-squares slope in log-log), and the points used."""

    exponent: float
    low: float
    high: float
    points: int
    coefficient: float = float("nan")
    """``c`` of ``y ≈ c N^k`` (the fitted line's value at N = 1)."""
    n_min: int = 3
    """The smallest N the fit used."""

    def at(self, n):
        """The fitted line ``c N^k`` at ``n`` (a number or a numpy array)."""
        return self.coefficient * np.asarray(n, dtype=float) ** self.exponent

    def contains(self, k: float) -> bool:
        """Whether ``k`` lies in the 95 % interval (False where there is none)."""
        return math.isfinite(self.low) and self.low <= k <= self.high

    def __str__(self) -> str:
        if not math.isfinite(self.exponent):
            return "–"
        if not math.isfinite(self.low):
            return f"{self.exponent:.2f}"
        return f"{self.exponent:.2f} [{self.low:.2f}, {self.high:.2f}]"


def fit_growth(n: Iterable[float], y: Iterable[float], n_min: int = 3, confidence: float = 0.95) -> Growth:
    """Least-squares ``k`` of ``log y = log c + k log N`` over the points with ``N ≥ n_min`` and its
    confidence interval (NaN with fewer than 3 points; the interval needs at least 3)."""
    from scipy import stats  # scipy.stats is 1.0 s of import: only a growth fit needs it

    n, y = np.asarray(list(n), dtype=float), np.asarray(list(y), dtype=float)
    keep = (n >= n_min) & np.isfinite(y) & (y > 0)
    m = int(keep.sum())
    if m < 3:
        return Growth(float("nan"), float("nan"), float("nan"), m)
    x, z = np.log(n[keep]), np.log(y[keep])
    if np.ptp(x) == 0:
        return Growth(float("nan"), float("nan"), float("nan"), m)
    slope, intercept = np.polyfit(x, z, 1)
    residual = z - (slope * x + intercept)
    dof = m - 2
    coefficient = math.exp(float(intercept))
    if dof < 1:
        return Growth(float(slope), float("nan"), float("nan"), m, coefficient, n_min)
    stderr = math.sqrt(float(residual @ residual) / dof / float(((x - x.mean()) ** 2).sum()))
    half = float(stats.t.ppf(0.5 + confidence / 2, dof)) * stderr
    return Growth(float(slope), float(slope - half), float(slope + half), m, coefficient, n_min)


def fit_exponent(n: Iterable[float], y: Iterable[float], n_min: int = 3) -> float:
    """Least-squares ``k`` of ``y ≈ c N^k`` over the points with ``N ≥ n_min`` (NaN with fewer than 3)."""
    return fit_growth(n, y, n_min).exponent


def stopped_at(g) -> str:
    """Where a series of sizes stopped, from its first row that did not form: ``formation timeout at N = 19``,
    ``formation predicted over the limit at N = 20`` (skipped before it ran), ``error at N = 7``; ``""`` if none."""
    stop = g[g.status != "ok"].sort_values("dof")
    if not len(stop) or stop.dof.iloc[0] != stop.dof.iloc[0]:
        return ""
    first, n = stop.iloc[0], int(stop.dof.iloc[0])
    kind = first.status if first.status in REFUSED else first.status.split(" ")[0]   # a tally: "skipped 2"
    if kind == "skipped" and str(first.get("error") or "").startswith(PREDICTED):
        return f"formation predicted over the limit at N = {n}"
    if kind == "skipped" and str(first.get("error") or "").startswith(CHECK_STOPPED):
        return f"the check's limit (the harness's) before N = {n}"
    return f"{'formation ' if kind in KILLED else ''}{kind} at N = {n}"


def scale_summary(frame, n_min: int = 3):
    """One row per (method, backend, target): the largest N formed, the time there, the fitted growth
    exponents with their 95 % intervals, which limit stopped it (the formation's: ``stopped``) and
    where the harness's check did not finish or failed (``check``)."""
    table = summary(frame)
    rows = []
    for (method, backend, target), g in table.groupby(["method", "backend", "target"], sort=False):
        ok = g[g.status == "ok"].sort_values("dof")
        seconds = formation_seconds(ok)
        size = ok.ops_after_cse if target != "tau" and ok.ops_after_cse.notna().any() else \
            ok.ops_equations_after_cse
        time_growth, size_growth = fit_growth(ok.dof, seconds, n_min), fit_growth(ok.dof, size, n_min)
        stopped = stopped_at(g)
        unchecked = {}
        for _, r in ok.iterrows():
            if r.check_status != "ok":
                unchecked.setdefault(r.check_status.split(" ")[0] or "unknown", []).append(str(int(r.dof)))
        rows.append({
            "method": method, "backend": backend, "target": target,
            "n_max": int(ok.dof.max()) if len(ok) else None,
            "seconds_at_n_max": float(seconds.iloc[-1]) if len(ok) else float("nan"),
            "slowest_cell_s": float(seconds.max()) if len(ok) else float("nan"),
            "slowest_check_s": float(ok.check_s.max()) if len(ok) else float("nan"),
            "time_exponent": time_growth.exponent, "time_exponent_low": time_growth.low,
            "time_exponent_high": time_growth.high,
            "size_exponent": size_growth.exponent, "size_exponent_low": size_growth.low,
            "size_exponent_high": size_growth.high,
            "equivalent": _all_equivalent(ok, tallied=True),
            "stopped": stopped,
            "check": "; ".join(f"check {k} at N = {', '.join(v)}" for k, v in unchecked.items()) if unchecked else "ok",
        })
    return pd.DataFrame(rows)


def complete_cells(rows: list[dict]) -> set[tuple[str, str, str]]:
    """The ``(robot, method, backend)`` of the cells some run wrote whole: as many rows of that run as
    its rows' ``cell_rows`` says (rows of stores written before ``cell_rows`` count as whole)."""
    counts: dict[tuple, int] = {}
    expected: dict[tuple, int] = {}
    for row in rows:
        key = (row.get("robot"), row.get("method"), row.get("backend"), row.get("run_id"))
        counts[key] = counts.get(key, 0) + 1
        expected[key] = row.get("cell_rows") or 1
    return {key[:3] for key, n in counts.items() if n >= expected[key]}


def family_size(robot: str) -> tuple[str | None, int]:
    """``("chain", N)`` of ``chain:N[:SEED]`` (the seed is part of the family), else ``(None, 0)``."""
    parts = robot.split(":")
    if len(parts) >= 2 and parts[1].isdigit():
        return ":".join([parts[0], *parts[2:]]), int(parts[1])
    return None, 0


def load_frame(folder):
    """The evaluation store of ``folder`` as a DataFrame (empty if there is none)."""
    path = Path(folder) / EVALUATION_FILENAME
    if not path.exists():
        return pd.DataFrame()
    rows, problems = read_records(path)
    kept = [row for row in rows if all(k in row for k in EVALUATION_KEY)]
    if len(kept) < len(rows):
        problems.append(f"{path}: {len(rows) - len(kept)} rows lack {', '.join(EVALUATION_KEY)} (not rows of 'eombench "
                        "evaluate'); skipped")
    frame = pd.DataFrame(kept)
    frame = frame.drop_duplicates(list(EVALUATION_KEY), keep="last") if not frame.empty else frame
    frame.attrs["problems"] = problems
    return frame


def best_table(frame):
    """Per robot, method, backend and function: the best C build's batch time and its ratio to Pinocchio C++."""
    if frame.empty:
        return pd.DataFrame()
    ok = frame[(frame["status"] == "ok") & (frame["method"] != PINOCCHIO) & frame["build"].isin(["O2", "O3-native"])]
    if ok.empty:
        return pd.DataFrame()
    best = ok.loc[ok.groupby(["robot", "method", "backend", "function"])["batch_us"].idxmin()]
    return best[["robot", "dof", "method", "backend", "function", "build", "batch_us", "single_us", "pinocchio_us",
                 "ratio", "ops_after_cse", "compile_s", "object_bytes"]].reset_index(drop=True)


__all__ = ["Growth", "at_a_glance", "best_table", "complete_cells", "fit_exponent", "fit_growth",
           "formation_seconds", "is_peer_row", "latest", "load_frame", "normalized", "peer_comparison",
           "scale_summary", "stopped_at", "summary"]
