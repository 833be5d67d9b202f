"""Picture of a bond graph: labels, junctions, half-arrows (power) and causal strokes, as PNG."""

from __future__ import annotations

import math
import os
from collections import deque

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from motor_sim.bondgraph.causality import CausalAssignment, assign_causality
from motor_sim.bondgraph.elements import BondGraphModel
from motor_sim.bondgraph.errors import CausalityError

_HALF_ARROW = 0.2  # data units
_STROKE = 0.26
_DERIVATIVE_COLOUR = "#c0392b"
_BOND_COLOUR = "#1f3a5f"
_SIGNAL_COLOUR = "#d35400"


def _auto_layout(model: BondGraphModel) -> dict[str, tuple[float, float]]:
    """Breadth-first layered placement for models without a ``layout:`` section."""
    names = list(model.elements)
    depth: dict[str, int] = {}
    for start in names:
        if start in depth:
            continue
        depth[start] = max(depth.values(), default=-1) + 1
        queue = deque([start])
        while queue:
            n = queue.popleft()
            for b in model.bonds_of(n):
                m = b.other(n)
                if m not in depth:
                    depth[m] = depth[n] + 1
                    queue.append(m)
    layers: dict[int, list[str]] = {}
    for n in names:
        layers.setdefault(depth[n], []).append(n)
    pos = {}
    for d, members in layers.items():
        for i, n in enumerate(members):
            pos[n] = (1.6 * d, 1.3 * (i - (len(members) - 1) / 2))
    return pos


def _half_size(label: str, junction: bool) -> tuple[float, float]:
    """Half width and height of the box a label occupies, in data units."""
    if junction:
        return 0.2, 0.2
    return 0.043 * len(label) + 0.07, 0.16


def _trim(
    p: tuple[float, float], q: tuple[float, float], half: tuple[float, float]
) -> tuple[float, float]:
    """Point where the segment p->q leaves the box of size ``half`` around p."""
    dx, dy = q[0] - p[0], q[1] - p[1]
    tx = half[0] / abs(dx) if dx else math.inf
    ty = half[1] / abs(dy) if dy else math.inf
    t = min(tx, ty, 0.45)
    return p[0] + t * dx, p[1] + t * dy


def render_png(model: BondGraphModel, path: str | os.PathLike[str]) -> None:
    """Draw ``model`` with its causality to a PNG file at ``path``.

    Half-arrows point in the positive power direction; the causal stroke sits at the bond end
    whose element receives the effort. Derivative-causality storage is drawn in red with the
    partner it is reflected into. If causality cannot be assigned, the graph is drawn without
    strokes and the conflict is printed under it.
    """
    causal: CausalAssignment | None
    problem = ""
    try:
        causal = assign_causality(model)
    except CausalityError as err:
        causal, problem = None, str(err)
    pos = dict(_auto_layout(model))
    pos.update(model.layout)
    xs = [p[0] for p in pos.values()]
    ys = [p[1] for p in pos.values()]
    width = max(xs) - min(xs) + 2.4
    height = max(ys) - min(ys) + 2.2
    # An Agg canvas of its own: no pyplot, so the process-wide backend is left alone.
    fig = Figure(figsize=(width * 1.05, height * 1.05), dpi=150)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    _draw(ax, model, pos, causal)
    title = f"Bond graph: {model.name}"
    ax.set_title(title, fontsize=13, fontweight="bold")
    legend = (
        "half-arrow: positive power direction    |  causal stroke at the end that "
        "receives the effort    red: derivative causality (reflected)    dashed full arrow: "
        "signal (activated bond)"
    )
    if problem:
        legend = f"causality not assigned: {problem}"
    ax.text(
        0.5,
        0.01,
        legend,
        transform=ax.transAxes,
        ha="center",
        va="bottom",
        fontsize=8,
        color="#555555",
        wrap=True,
    )
    ax.set_xlim(min(xs) - 1.2, max(xs) + 1.2)
    ax.set_ylim(min(ys) - 1.3, max(ys) + 0.9)
    ax.set_aspect("equal")
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(os.fspath(path), facecolor="white")


def _draw(
    ax: Axes,
    model: BondGraphModel,
    pos: dict[str, tuple[float, float]],
    causal: CausalAssignment | None,
) -> None:
    """Draw elements and bonds on ``ax``."""
    derivative = set(causal.derivative_storages()) if causal else set()
    for name, el in model.elements.items():
        x, y = pos[name]
        colour = _DERIVATIVE_COLOUR if name in derivative else "black"
        if el.kind.is_junction:
            ax.text(
                x,
                y,
                el.kind.value,
                ha="center",
                va="center",
                fontsize=15,
                fontweight="bold",
                color=colour,
            )
        else:
            ax.text(x, y, el.label(), ha="center", va="center", fontsize=10, color=colour)
        if name in derivative and causal is not None:
            partner = causal.storage[name].reflected_into
            ax.text(
                x,
                y + 0.27,
                f"derivative, reflected into {partner}",
                ha="center",
                va="bottom",
                fontsize=7,
                color=colour,
                style="italic",
            )
    _draw_signals(ax, model, pos)
    for bond in model.bonds:
        a, b = model.elements[bond.tail], model.elements[bond.head]
        pa, pb = pos[bond.tail], pos[bond.head]
        start = _trim(pa, pb, _half_size(a.label(), a.kind.is_junction))
        end = _trim(pb, pa, _half_size(b.label(), b.kind.is_junction))
        bad = bond.tail in derivative or bond.head in derivative
        colour = _DERIVATIVE_COLOUR if bad else _BOND_COLOUR
        ax.plot(
            [start[0], end[0]], [start[1], end[1]], color=colour, lw=1.6, solid_capstyle="round"
        )
        dx, dy = end[0] - start[0], end[1] - start[1]
        length = math.hypot(dx, dy) or 1.0
        ux, uy = dx / length, dy / length
        nx, ny = -uy, ux  # left normal
        # Half-arrow: one barb on the left side of the tip.
        bx = end[0] - _HALF_ARROW * (ux * math.cos(0.6)) + _HALF_ARROW * nx * math.sin(0.6)
        by = end[1] - _HALF_ARROW * (uy * math.cos(0.6)) + _HALF_ARROW * ny * math.sin(0.6)
        ax.plot([end[0], bx], [end[1], by], color=colour, lw=1.6, solid_capstyle="round")
        if a.kind.is_sensor or b.kind.is_sensor:
            # An activated bond (sensor): a full arrow, as in block diagrams.
            cx = end[0] - _HALF_ARROW * (ux * math.cos(0.6)) - _HALF_ARROW * nx * math.sin(0.6)
            cy = end[1] - _HALF_ARROW * (uy * math.cos(0.6)) - _HALF_ARROW * ny * math.sin(0.6)
            ax.plot([end[0], cx], [end[1], cy], color=colour, lw=1.6, solid_capstyle="round")
        if causal is not None:
            at = end if causal.stroke_end[bond.name] == bond.head else start
            h = _STROKE / 2
            ax.plot(
                [at[0] - h * nx, at[0] + h * nx],
                [at[1] - h * ny, at[1] + h * ny],
                color=colour,
                lw=2.2,
                solid_capstyle="butt",
            )
        mx, my = (start[0] + end[0]) / 2, (start[1] + end[1]) / 2
        ax.text(
            mx - 0.16 * nx,
            my - 0.16 * ny,
            bond.name[1:] if bond.name[1:].isdigit() else bond.name,
            ha="center",
            va="center",
            fontsize=7,
            color="#777777",
        )


def _draw_signals(ax: Axes, model: BondGraphModel, pos: dict[str, tuple[float, float]]) -> None:
    """Signals (activated bonds into modulated elements and op-amps) as dashed full arrows."""
    from motor_sim.bondgraph.block_diagram import block_diagram

    try:
        arrows = [a for a in block_diagram(model).arrows if a.variable == "signal"]
    except CausalityError:
        return
    for arrow in arrows:
        p, q = pos[arrow.tail], pos[arrow.head]
        ax.annotate(
            "",
            xy=_trim(q, p, (0.35, 0.2)),
            xytext=_trim(p, q, (0.25, 0.2)),
            arrowprops={"arrowstyle": "-|>", "color": _SIGNAL_COLOUR, "lw": 1.1, "ls": "--"},
        )
        ax.text(
            (p[0] + q[0]) / 2,
            (p[1] + q[1]) / 2 + 0.12,
            arrow.label,
            fontsize=7,
            color=_SIGNAL_COLOUR,
            ha="center",
        )
