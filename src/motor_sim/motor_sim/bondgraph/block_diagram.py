"""The block diagram derived from the causal bond graph (the paper's Fig 4), structure and picture.

The causal strokes say which way each variable is computed: on every bond the effort goes from
the element that imposes it to the one that receives it, the flow the other way. So every bond
becomes two signal arrows, every junction a summing point (a 0-junction sums flows and broadcasts
its effort, a 1-junction the dual), every storage in integral causality an integrator, every R a
gain (R in resistance causality, 1/R in conductance), TF/GY gains, sources inputs, and the
activated bonds stay what they already are: signals.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import sympy as sp

from motor_sim.bondgraph.causality import assign_causality
from motor_sim.bondgraph.elements import BondGraphModel, ElementKind, OutputKind


@dataclass(frozen=True)
class Block:
    """One block: ``kind`` is sum, integrator, differentiator, gain, input, modulated or sensor."""

    name: str
    kind: str
    label: str


@dataclass(frozen=True)
class Arrow:
    """A signal from block ``tail`` to block ``head``; ``variable`` is effort, flow or signal."""

    tail: str
    head: str
    label: str
    variable: str


@dataclass(frozen=True)
class BlockDiagram:
    """Blocks (one per element) and arrows (two per bond, one per signal use)."""

    model: BondGraphModel
    blocks: tuple[Block, ...]
    arrows: tuple[Arrow, ...]


def _block(model: BondGraphModel, name: str, causal) -> Block:
    el = model.elements[name]
    k = el.kind
    mod = sp.sstr(el.modulus) if el.modulus is not None else ""
    if k is ElementKind.ZERO:
        return Block(name, "sum", "Σf → e")
    if k is ElementKind.ONE:
        return Block(name, "sum", "Σe → f")
    if k.is_storage:
        if causal.storage[name].integral:
            return Block(name, "integrator", f"1/({mod} s)")
        return Block(name, "differentiator", f"{mod} s")
    if k is ElementKind.R:
        if el.is_nonlinear:
            law = el.law_expression if el.law_expression is not None else f"{mod} sign(f)"
            return Block(name, "gain", f"e = {sp.sstr(law)}")
        return Block(name, "gain", mod if causal.resistance_causality(name) else f"1/({mod})")
    if k.is_two_port:
        return Block(name, "gain", f"{k.value} {mod}")
    if k.is_source:
        return Block(name, "input", str(el.input_name))
    if k in (ElementKind.MSE, ElementKind.MSF):
        return Block(name, "modulated", sp.sstr(el.expression))
    if k is ElementKind.OPAMP:
        return Block(name, "modulated", "nullor (ideal)" if el.ideal else f"-{mod}·(e- − e+)")
    return Block(name, "sensor", f"{k.value}: {name}")


def block_diagram(model: BondGraphModel) -> BlockDiagram:
    """Derive the block diagram of ``model`` from its causal assignment."""
    causal = assign_causality(model)
    blocks = tuple(_block(model, n, causal) for n in model.elements)
    arrows: list[Arrow] = []
    for b in model.bonds:
        receiver = causal.stroke_end[b.name]
        imposer = b.other(receiver)
        arrows.append(Arrow(imposer, receiver, f"e{b.name[1:]}", "effort"))
        arrows.append(Arrow(receiver, imposer, f"f{b.name[1:]}", "flow"))
    sensed = {s.name: s.target for s in model.signals if s.kind is not OutputKind.EXPRESSION}
    sensed |= {
        n: model.bonds_of(n)[0].other(n) for n, e in model.elements.items() if e.kind.is_sensor
    }
    bond_ends = {b.name: b.head for b in model.bonds}
    for name, el in model.elements.items():
        used: set[str] = set()
        for expr in (el.expression, el.modulus):
            if expr is not None:
                used |= {str(s) for s in expr.free_symbols}
        for sig in sorted(used & set(sensed)):
            source = bond_ends.get(sensed[sig], sensed[sig])
            if model.elements[name].kind.is_sensor:
                continue
            arrows.append(Arrow(source, name, sig, "signal"))
        if el.kind is ElementKind.OPAMP:
            for end in (el.minus, el.plus):
                if end is not None:
                    arrows.append(Arrow(bond_ends.get(end, end), name, f"e({end})", "signal"))
    return BlockDiagram(model, blocks, tuple(arrows))


_COLOURS = {"effort": "#1f5fa8", "flow": "#2e8b57", "signal": "#d35400"}
_FACE = {
    "sum": "#fdf2e9",
    "integrator": "#e8f1fb",
    "differentiator": "#fbe9e7",
    "gain": "#f4f6f7",
    "input": "#eafaf1",
    "modulated": "#fef9e7",
    "sensor": "#f5eef8",
}


def render_block_diagram(model: BondGraphModel, path: str | os.PathLike[str]) -> None:
    """Draw the derived block diagram to a PNG at ``path`` (positions from ``layout:``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from motor_sim.bondgraph.render import _auto_layout

    diagram = block_diagram(model)
    pos = dict(_auto_layout(model))
    pos.update(model.layout)
    scale = 1.5
    pos = {k: (x * scale, y * scale) for k, (x, y) in pos.items()}
    xs = [p[0] for p in pos.values()]
    ys = [p[1] for p in pos.values()]
    fig = Figure(figsize=((max(xs) - min(xs) + 3) * 0.75, (max(ys) - min(ys) + 3) * 0.75), dpi=130)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    pair_count: dict[frozenset[str], int] = {}
    for arrow in diagram.arrows:
        key = frozenset((arrow.tail, arrow.head))
        k = pair_count.get(key, 0)
        pair_count[key] = k + 1
        (x0, y0), (x1, y1) = pos[arrow.tail], pos[arrow.head]
        dx, dy = x1 - x0, y1 - y0
        length = math.hypot(dx, dy) or 1.0
        nx, ny = -dy / length, dx / length
        # Effort and flow of one bond run side by side (the normal flips with the direction).
        offset = 0.14 * (1 + k // 2)
        ox, oy = offset * nx, offset * ny
        colour = _COLOURS[arrow.variable]
        ax.annotate(
            "",
            xy=(x1 - 0.3 * dx / length + ox, y1 - 0.3 * dy / length + oy),
            xytext=(x0 + 0.3 * dx / length + ox, y0 + 0.3 * dy / length + oy),
            arrowprops={
                "arrowstyle": "-|>",
                "color": colour,
                "lw": 1.0,
                "linestyle": "--" if arrow.variable == "signal" else "-",
            },
        )
        ax.text(
            (x0 + x1) / 2 + 2.2 * ox,
            (y0 + y1) / 2 + 2.2 * oy,
            arrow.label,
            fontsize=5.5,
            color=colour,
            ha="center",
            va="center",
        )
    for block in diagram.blocks:
        x, y = pos[block.name]
        style = "circle,pad=0.25" if block.kind == "sum" else "round,pad=0.25"
        ax.text(
            x,
            y,
            block.label if block.kind == "sum" else f"{block.label}\n{block.name}",
            ha="center",
            va="center",
            fontsize=6.5,
            bbox={"boxstyle": style, "fc": _FACE[block.kind], "ec": "#555555", "lw": 0.8},
        )
    handles = [Line2D([], [], color=c, label=v) for v, c in _COLOURS.items()]
    ax.legend(handles=handles, loc="lower right", fontsize=7, title="arrow carries")
    ax.set_title(f"Block diagram derived from the causal bond graph: {model.name}", fontsize=11)
    ax.set_xlim(min(xs) - 1.5, max(xs) + 1.5)
    ax.set_ylim(min(ys) - 1.5, max(ys) + 1.2)
    ax.set_aspect("equal")
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(os.fspath(path), facecolor="white")
