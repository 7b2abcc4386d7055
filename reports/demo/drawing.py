"""The mechanism as inline SVG: its links along a path, as a strip of frames and an SMIL animation."""

from __future__ import annotations

import html
import math

import numpy as np
import sympy as sp

from eombench.methods.steps import link_name
from eombench.robots.assembly import coordinate_symbols, link_placements
from eombench.robots.constraints import JointCoupling

# ---------------------------------------------------------------------------
# The mechanism as inline SVG: a strip of frames and an SMIL animation
# ---------------------------------------------------------------------------

LINK_COLOURS = ("#1f77b4", "#e6750a", "#2ca02c", "#9467bd", "#8c564b", "#d62790", "#17becf", "#7f7f0e")
CUT_COLOUR = "#c0102a"


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    norm = np.linalg.norm(v)
    return v / norm if norm > 1e-12 else v


class Drawing:
    """The links of ``robot`` along a path ``q[k]`` (frames × n), projected on the screen.

    Each link is drawn as bars from its joint's origin to what it carries — the origins of its children's
    joints and its constraint points (or its centre of mass, if it carries nothing) — with a dot at its
    centre of mass; the base's pivots as small triangles, each cut point as a red ring.  Points come from
    :func:`eombench.robots.assembly.link_placements` (compiled once, evaluated with floats).  A planar
    mechanism (all revolute axes parallel, prismatic ones normal to them) is drawn in its plane, with
    gravity pointing down; a spatial one in a fixed oblique projection."""

    def __init__(self, robot, q: np.ndarray):
        self.robot = robot
        n, L = robot.dof, len(robot.links)
        symbols = coordinate_symbols(n)
        frames = link_placements(robot, symbols)
        flat = [e for R, p in frames for e in list(R) + list(p)]
        self._placements = sp.lambdify([symbols], flat, "numpy")
        self.children = {k: [j.child for j in robot.joints if j.parent == k] for k in range(L)}
        self.points = {k: [] for k in range(L)}                 # constraint points fixed in link k
        self.cuts = []                                          # (link, point) of each cut's P
        for c in robot.constraints:
            if isinstance(c, JointCoupling):
                continue
            self.points[c.body1].append(np.array([float(x) for x in c.point1]))
            self.points[c.body2].append(np.array([float(x) for x in c.point2]))
            self.cuts.append((c.body1, np.array([float(x) for x in c.point1])))
        self.joint_of = {j.child: j for j in robot.joints}
        self.q = np.asarray(q, dtype=float)
        self.u, self.v, self.view = self._view(self._frames(self.q[0]))
        every = [self.scene(x) for x in self.q]
        xy = np.array([p for sc in every for p in self._all_points(sc)])
        self.low, self.high = xy.min(axis=0), xy.max(axis=0)
        # the rails of prismatic joints on the base: the segment their slider's origin runs along
        self.rails = [(min(pts, key=lambda p: p @ d), max(pts, key=lambda p: p @ d))
                      for k in range(len(every[0]["rails"]))
                      for pts in [[sc["rails"][k] for sc in every]]
                      for d in [_unit(pts[-1] - pts[0]) if np.linalg.norm(pts[-1] - pts[0]) > 1e-9
                                else np.array([1.0, 0])]]

    # -- geometry ---------------------------------------------------------
    def _frames(self, q) -> list[tuple[np.ndarray, np.ndarray]]:
        values = [np.broadcast_to(np.asarray(v, dtype=float), ()) for v in self._placements(np.asarray(q, float))]
        values = np.array([float(v) for v in values]).reshape(len(self.robot.links), 12)
        return [(row[:9].reshape(3, 3), row[9:]) for row in values]

    def _view(self, frames):
        """Screen axes ``u`` (right) and ``v`` (up), and a description of the view."""
        g = np.array([float(x) for x in self.robot.gravity])
        axes = []
        for j in self.robot.joints:
            R_parent = frames[j.parent][0]
            axes.append((j.is_revolute, _unit(R_parent @ np.array(j.origin_rotation, dtype=float)
                                               @ np.array([float(a) for a in j.axis]))))
        revolute = [a for r, a in axes if r]
        prismatic = [a for r, a in axes if not r]
        normal = revolute[0] if revolute else (_unit(np.cross(prismatic[0], prismatic[1])) if len(prismatic) > 1
                                               else None)
        planar = (normal is not None and np.linalg.norm(normal) > 0.5
                  and all(np.linalg.norm(np.cross(a, normal)) < 1e-9 for a in revolute)
                  and all(abs(a @ normal) < 1e-9 for a in prismatic))
        if planar:
            up = -g - (-g @ normal) * normal
            if np.linalg.norm(up) < 1e-9:
                candidates = [np.eye(3)[k] - (np.eye(3)[k] @ normal) * normal for k in (1, 2, 0)]
                up = max(candidates, key=np.linalg.norm)
            v = _unit(up)
            u = np.cross(v, normal)
            names = {0: "y–z", 1: "z–x", 2: "x–y"}
            k = int(np.argmax(np.abs(normal)))
            plane = (f"the {names[k]} plane" if abs(abs(normal[k]) - 1) < 1e-9
                     else "the plane normal to (" + ", ".join(f"{x:.3g}" for x in normal) + ")")
            return u, v, f"planar: drawn in {plane}, seen from {'+' if normal[k] > 0 else '−'}{'xyz'[k]}"
        up = _unit(-g) if np.linalg.norm(g) > 0 else np.array([0.0, 0.0, 1.0])
        e1 = _unit(np.array([1.0, 0, 0]) - up[0] * up) if abs(up[0]) < 0.9 else _unit(np.array([0, 1.0, 0])
                                                                                      - up[1] * up)
        e2 = np.cross(up, e1)
        azimuth, elevation = math.radians(35), math.radians(20)
        d = (math.cos(elevation) * (math.cos(azimuth) * e1 - math.sin(azimuth) * e2) + math.sin(elevation) * up)
        v = _unit(up - (up @ d) * d)
        u = np.cross(v, d)
        return u, v, "spatial: a fixed oblique projection (azimuth 35°, elevation 20°), gravity down"

    def scene(self, q) -> dict:
        """Screen points at ``q``: per link its bars (polyline), joint origin, centre of mass; the base's
        pivots; the cut points."""
        frames = self._frames(q)
        to2 = lambda p: np.array([p @ self.u, p @ self.v])  # noqa: E731
        links = []
        for k in range(1, len(self.robot.links)):
            R, p = frames[k]
            com = p + R @ np.array([float(x) for x in self.robot.links[k].com])
            ends = [frames[c][1] for c in self.children[k]] + [p + R @ x for x in self.points[k]]
            ends = [e for e in ends if np.linalg.norm(e - p) > 1e-9] or [com]
            bars = [to2(p)]
            for e in ends:
                bars += [to2(e), to2(p)]
            links.append({"link": k, "bars": bars[:-1] if len(bars) > 1 else bars, "origin": to2(p),
                          "com": to2(com), "revolute": self.joint_of[k].is_revolute})
        pivots = [to2(np.array([float(x) for x in j.origin_xyz]))
                  for j in self.robot.joints if j.parent == 0 and j.is_revolute]
        pivots += [to2(np.array([float(x) for x in c.point2])) for c in self.robot.constraints
                   if getattr(c, "body2", None) == 0]
        rails = [to2(frames[j.child][1]) for j in self.robot.joints if j.parent == 0 and not j.is_revolute]
        cuts = [to2(frames[b][1] + frames[b][0] @ x) for b, x in self.cuts]
        return {"links": links, "pivots": pivots, "rails": rails, "cuts": cuts}

    @staticmethod
    def _all_points(scene):
        for link in scene["links"]:
            yield from link["bars"]
            yield link["com"]
        yield from scene["pivots"]
        yield from scene["cuts"]

    # -- SVG ----------------------------------------------------------------
    def _mapper(self, width: float, height: float, margin: float):
        span = np.maximum(self.high - self.low, 1e-9)
        scale = min((width - 2 * margin) / span[0], (height - 2 * margin) / span[1])
        off = np.array([(width - scale * span[0]) / 2, (height - scale * span[1]) / 2])

        def at(p):
            return (off[0] + scale * (p[0] - self.low[0]), height - off[1] - scale * (p[1] - self.low[1]))
        return at, scale

    def _size(self, width: float, margin: float) -> float:
        span = np.maximum(self.high - self.low, 1e-9)
        return float(min(max(2 * margin + (width - 2 * margin) * span[1] / span[0], 0.45 * width), 1.1 * width))

    @staticmethod
    def _pts(points, at) -> str:
        return " ".join(f"{x:.1f},{y:.1f}" for x, y in (at(p) for p in points))

    def _static(self, scene, at, unit: float, trace=None) -> list[str]:
        """Ground, pivots and (optionally) the cut point's path: what does not move."""
        out = []
        pivots = [at(p) for p in scene["pivots"]]
        if len(pivots) > 1:
            xs = [x for x, _ in pivots]
            y = max(y for _, y in pivots) + 1.6 * unit
            out.append(f"<line x1='{min(xs) - 2 * unit:.1f}' y1='{y:.1f}' x2='{max(xs) + 2 * unit:.1f}' "
                       f"y2='{y:.1f}' stroke='#999' stroke-dasharray='{unit:.1f} {unit / 2:.1f}'/>")
        for x, y in pivots:
            out.append(f"<path d='M{x:.1f},{y:.1f} l{-unit:.1f},{1.6 * unit:.1f} h{2 * unit:.1f} z' fill='#bbb' "
                       f"stroke='#666' stroke-width='{unit / 5:.2f}'/>")
        for a, b in self.rails:
            (x1, y1), (x2, y2) = at(a), at(b)
            length = max(math.hypot(x2 - x1, y2 - y1), 1e-9)
            ex, ey = 2 * unit * (x2 - x1) / length, 2 * unit * (y2 - y1) / length
            out.append(f"<line x1='{x1 - ex:.1f}' y1='{y1 - ey:.1f}' x2='{x2 + ex:.1f}' y2='{y2 + ey:.1f}' "
                       f"stroke='#999' stroke-width='{unit * 1.6:.1f}' stroke-opacity='0.5'/>")
        if trace is not None and len(trace) > 1:
            out.append(f"<polyline class='cut-path' points='{self._pts(trace, at)}' fill='none' stroke='{CUT_COLOUR}' "
                       f"stroke-opacity='0.35' stroke-width='{unit / 4:.2f}' stroke-dasharray='{unit / 2:.1f} "
                       f"{unit / 2:.1f}'/>")
        return out

    def _links(self, scene, at, unit: float) -> list[str]:
        out = []
        for link in scene["links"]:
            colour = LINK_COLOURS[(link["link"] - 1) % len(LINK_COLOURS)]
            out.append(f"<polyline points='{self._pts(link['bars'], at)}' fill='none' stroke='{colour}' "
                       f"stroke-width='{unit * 0.9:.2f}' stroke-linecap='round' stroke-linejoin='round'/>")
        for link in scene["links"]:
            x, y = at(link["origin"])
            out.append(self._joint(x, y, unit, link["revolute"]))
            cx, cy = at(link["com"])
            out.append(f"<circle cx='{cx:.1f}' cy='{cy:.1f}' r='{unit * 0.45:.2f}' fill='#222'/>")
        for p in scene["cuts"]:
            x, y = at(p)
            out.append(f"<circle cx='{x:.1f}' cy='{y:.1f}' r='{unit * 0.9:.2f}' fill='white' stroke='{CUT_COLOUR}' "
                       f"stroke-width='{unit * 0.4:.2f}'/>")
        return out

    @staticmethod
    def _joint(x, y, unit, revolute) -> str:
        if revolute:
            return (f"<circle cx='{x:.1f}' cy='{y:.1f}' r='{unit * 0.6:.2f}' fill='white' stroke='#333' "
                    f"stroke-width='{unit * 0.25:.2f}'/>")
        return (f"<rect x='{x - unit:.1f}' y='{y - 0.7 * unit:.1f}' width='{2 * unit:.1f}' height='{1.4 * unit:.1f}' "
                f"fill='white' stroke='#333' stroke-width='{unit * 0.25:.2f}'/>")

    def _cut_trace(self, q) -> list:
        return [sc["cuts"][0] for sc in (self.scene(x) for x in q) if sc["cuts"]]

    def strip(self, t: np.ndarray, count: int) -> str:
        """``count`` frames evenly along the path, side by side, each with its time."""
        count = min(count, len(self.q))
        picks = np.unique(np.round(np.linspace(0, len(self.q) - 1, count)).astype(int))
        w, margin = 150.0, 14.0
        h = self._size(w, margin) + 18
        at, scale = self._mapper(w, h - 18, margin)
        unit = 4.0
        trace = self._cut_trace(self.q)
        panels = []
        for k, idx in enumerate(picks):
            sc = self.scene(self.q[idx])
            body = self._static(sc, at, unit, trace) + self._links(sc, at, unit)
            panels.append(f"<g class='frame' transform='translate({k * w:.1f},0)'>"
                          f"<rect x='1' y='1' width='{w - 2:.1f}' "
                          f"height='{h - 2:.1f}' fill='#fcfcfc' stroke='#ddd'/>{''.join(body)}"
                          f"<text x='{w / 2:.1f}' y='{h - 6:.1f}' text-anchor='middle' font-size='12' "
                          f"fill='#444'>t = {t[idx]:.2f} s</text></g>")
        total = w * len(picks)
        return (f"<svg id='mechanism-frames' class='mechanism' xmlns='http://www.w3.org/2000/svg' "
                "font-family='system-ui, sans-serif' "
                f"viewBox='0 0 {total:.0f} {h:.0f}' width='100%' style='max-width:{total:.0f}px' role='img' "
                f"aria-label='{len(picks)} frames of the motion'>{''.join(panels)}</svg>")

    def matplotlib_animation(self, t: np.ndarray, title: str = ""):
        """The path as a matplotlib animation (``FuncAnimation``, one frame per state of the path at the times ``t``):
        the links' bars and centres of mass, the base's pivots and the cut points, in the same view as the SVG;
        ``.to_jshtml()`` makes it a self-contained player for a notebook."""
        # pyplot 0.40 s and its animation 0.01 s to import here: only for a notebook's motion, not every demo
        import matplotlib.pyplot as plt
        from matplotlib.animation import FuncAnimation  # with pyplot, above

        span = np.maximum(self.high - self.low, 1e-9)
        fig, ax = plt.subplots(figsize=(5.0, 5.0 * min(max(span[1] / span[0], 0.4), 1.6)))
        pad = 0.08 * span.max()
        ax.set_xlim(self.low[0] - pad, self.high[0] + pad)
        ax.set_ylim(self.low[1] - pad, self.high[1] + pad)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(title or self.view, fontsize=9)
        first = self.scene(self.q[0])
        for p in first["pivots"]:
            ax.plot(*p, marker="^", color="#444", markersize=9)
        bars = [ax.plot([], [], "-o", color=LINK_COLOURS[k % len(LINK_COLOURS)], lw=3, markersize=4)[0]
                for k in range(len(first["links"]))]
        masses = [ax.plot([], [], "o", color="black", markersize=3)[0] for _ in first["links"]]
        cuts = ax.plot([], [], "o", mfc="none", mec=CUT_COLOUR, markersize=9, mew=2)[0]
        clock = ax.text(0.02, 0.02, "", transform=ax.transAxes, fontsize=9, color="#444")

        def draw(k: int):
            scene = self.scene(self.q[k])
            for line, dot, link in zip(bars, masses, scene["links"]):
                xy = np.array(link["bars"])
                line.set_data(xy[:, 0], xy[:, 1])
                dot.set_data([link["com"][0]], [link["com"][1]])
            xy = np.array(scene["cuts"]).reshape(-1, 2)
            cuts.set_data(xy[:, 0], xy[:, 1])
            clock.set_text(f"t = {t[k]:.2f} s")
            return [*bars, *masses, cuts, clock]

        interval = 1000 * float(t[1] - t[0]) if len(t) > 1 else 100.0
        animation = FuncAnimation(fig, draw, frames=len(self.q), interval=interval, blit=True)
        plt.close(fig)                  # the player draws its frames itself; no still figure besides it
        return animation

    def animation(self, loop: np.ndarray, seconds: float) -> str:
        """The same path as an SMIL animation (``<animate>`` on the bars' points and the dots' centres),
        repeating; with a legend of the links."""
        w, margin = 460.0, 26.0
        scenes = [self.scene(x) for x in loop]
        first = scenes[0]
        aside = len(first["links"]) > 5                       # many links: the legend beside the drawing
        top = 0.0 if aside else 15.0 * (len(first["links"]) + bool(first["cuts"]))    # a band for the legend
        h = self._size(w, margin) + top
        at_drawing, scale = self._mapper(w, h - top, margin)
        at = lambda p: (lambda x, y: (x, y + top))(*at_drawing(p))  # noqa: E731
        unit = 6.0
        dur = f"{seconds:.3f}s"

        def animate(attribute, values) -> str:
            return (f"<animate attributeName='{attribute}' dur='{dur}' repeatCount='indefinite' calcMode='linear' "
                    f"values='{';'.join(values)}'/>")

        out = self._static(first, at, unit, self._cut_trace(self.q))
        for i, link in enumerate(first["links"]):
            colour = LINK_COLOURS[(link["link"] - 1) % len(LINK_COLOURS)]
            values = [self._pts(sc["links"][i]["bars"], at) for sc in scenes]
            out.append(f"<polyline class='link' data-link='{link['link']}' points='{values[0]}' fill='none' "
                       f"stroke='{colour}' stroke-width='{unit * 0.9:.2f}' stroke-linecap='round' "
                       f"stroke-linejoin='round'>{animate('points', values)}</polyline>")

        def moving_circle(key, r, style, cls, index=None) -> str:
            xs, ys = [], []
            for sc in scenes:
                x, y = at(sc["links"][index][key] if index is not None else sc["cuts"][key])
                xs.append(f"{x:.1f}")
                ys.append(f"{y:.1f}")
            return (f"<circle class='{cls}' cx='{xs[0]}' cy='{ys[0]}' r='{r:.2f}' {style}>{animate('cx', xs)}"
                    f"{animate('cy', ys)}</circle>")

        for i, link in enumerate(first["links"]):
            if link["revolute"]:
                out.append(moving_circle("origin", unit * 0.6,
                                         f"fill='white' stroke='#333' stroke-width='{unit / 4:.2f}'",
                                         "joint", i))
            else:
                xs, ys = zip(*[at(sc["links"][i]["origin"]) for sc in scenes])
                out.append(f"<rect class='joint' x='{xs[0] - unit:.1f}' y='{ys[0] - 0.7 * unit:.1f}' "
                           f"width='{2 * unit:.1f}' "
                           f"height='{1.4 * unit:.1f}' fill='white' stroke='#333' stroke-width='{unit / 4:.2f}'>"
                           f"{animate('x', [f'{x - unit:.1f}' for x in xs])}"
                           f"{animate('y', [f'{y - 0.7 * unit:.1f}' for y in ys])}</rect>")
            out.append(moving_circle("com", unit * 0.45, "fill='#222'", "com", i))
        for k in range(len(first["cuts"])):
            out.append(moving_circle(k, unit * 0.9,
                                     f"fill='white' stroke='{CUT_COLOUR}' stroke-width='{unit * 0.4:.2f}'",
                                     "cut", None))
        legend = []
        x0 = w + 8 if aside else 8
        for i, link in enumerate(first["links"]):
            colour = LINK_COLOURS[(link["link"] - 1) % len(LINK_COLOURS)]
            name = html.escape(link_name(self.robot, link["link"]).removeprefix("the "))
            legend.append(f"<g transform='translate({x0:.0f},{14 + 15 * i})'><rect width='14' height='4' y='-4' "
                          f"fill='{colour}'/><text x='19' y='0' font-size='12' fill='#333'>{name}</text></g>")
        if first["cuts"]:
            y = 14 + 15 * len(first["links"])
            legend.append(f"<g transform='translate({x0:.0f},{y})'><circle cx='7' cy='-2' r='4' fill='white' "
                          f"stroke='{CUT_COLOUR}' stroke-width='2'/><text x='19' y='2' font-size='12' fill='#333'>"
                          "cut point P (dashed: its path)</text></g>")
        if aside:
            h = max(h, 30 + 15 * len(first["links"]))
        w_all = w + 190 if aside else w
        return (f"<svg id='mechanism-animation' class='mechanism' xmlns='http://www.w3.org/2000/svg' "
                "font-family='system-ui, sans-serif' "
                f"viewBox='0 0 {w_all:.0f} {h:.0f}' width='{w_all:.0f}' height='{h:.0f}' role='img' "
                f"aria-label='the mechanism moving (SMIL animation, {seconds:.2f} s, repeating)'>"
                f"<rect width='{w:.0f}' height='{h:.0f}' fill='#fcfcfc' stroke='#ddd'/>{''.join(out)}"
                f"{''.join(legend)}</svg>")
