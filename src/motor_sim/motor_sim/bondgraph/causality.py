"""Sequential causality assignment (SCAP) with reflection of derivative-causality storage.

Convention: the causal stroke sits at the bond end whose element *receives* the effort (and
therefore returns the flow). An Se has its stroke at the far end, an Sf at its own end, an I in
integral causality at its own end, a C in integral causality at the far end.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

from motor_sim.bondgraph.elements import Bond, BondGraphModel, Element, ElementKind
from motor_sim.bondgraph.errors import CausalityError


@dataclass(frozen=True)
class StorageCausality:
    """Causality of one I or C element; ``reflected_into`` names the rigid partner if derivative."""

    element: str
    integral: bool
    reflected_into: str | None = None

    def text(self) -> str:
        """``integral``, or ``derivative, reflected into 'J_m'``."""
        if self.integral:
            return "integral"
        return f"derivative, reflected into '{self.reflected_into}'"


@dataclass(frozen=True)
class CausalAssignment:
    """Result of SCAP: the stroke end of every bond and the causality of every storage element."""

    model: BondGraphModel
    stroke_end: Mapping[str, str]
    storage: Mapping[str, StorageCausality]

    def effort_imposer(self, bond: str) -> str:
        """Element that imposes the effort on ``bond`` (the end without the stroke)."""
        b = _bond(self.model, bond)
        return b.other(self.stroke_end[bond])

    def resistance_causality(self, element: str) -> bool:
        """Whether a one-port receives flow and returns effort (stroke at the far end)."""
        (b,) = self.model.bonds_of(element)
        return self.stroke_end[b.name] != element

    def integral_storages(self) -> tuple[str, ...]:
        """Storage elements in integral causality, in file order (they carry the states)."""
        return tuple(n for n, s in self.storage.items() if s.integral)

    def derivative_storages(self) -> tuple[str, ...]:
        """Storage elements in derivative causality, in file order (reflected into partners)."""
        return tuple(n for n, s in self.storage.items() if not s.integral)


def _bond(model: BondGraphModel, name: str) -> Bond:
    """The bond called ``name``."""
    for b in model.bonds:
        if b.name == name:
            return b
    raise KeyError(name)


class _ConflictError(Exception):
    """Internal: a violated causal rule, carried up to be retried or turned into CausalityError."""

    def __init__(self, message: str, elements: tuple[str, ...]) -> None:
        super().__init__(message)
        self.message = message
        self.elements = elements


class _State:
    """Partial assignment with constraint propagation through junctions and two-ports."""

    def __init__(self, model: BondGraphModel) -> None:
        self.model = model
        self.stroke: dict[str, str] = {}
        self.origin: dict[str, str] = {}

    def copy(self) -> _State:
        """Independent copy, for trial assignments."""
        other = _State(self.model)
        other.stroke = dict(self.stroke)
        other.origin = dict(self.origin)
        return other

    def assign(self, bond: Bond, stroke_at: str, origin: str) -> None:
        """Put the stroke of ``bond`` at ``stroke_at`` and propagate the consequences."""
        if bond.name in self.stroke:
            if self.stroke[bond.name] != stroke_at:
                # Re-check the far element with the new stroke to name the conflict there.
                probe = self.copy()
                probe.stroke[bond.name] = stroke_at
                probe.origin[bond.name] = origin
                for end in (bond.tail, bond.head):
                    probe._forced(self.model.elements[end])
                raise _ConflictError(
                    f"causal conflict on bond {bond.name} ({bond.tail} -> {bond.head}): "
                    f"'{origin}' and '{self.origin[bond.name]}' disagree",
                    (origin, self.origin[bond.name]),
                )
            return
        self.stroke[bond.name] = stroke_at
        self.origin[bond.name] = origin
        queue = deque([bond.tail, bond.head])
        while queue:
            name = queue.popleft()
            for b, end, why in self._forced(self.model.elements[name]):
                if b.name not in self.stroke:
                    self.stroke[b.name] = end
                    self.origin[b.name] = why
                    queue.extend((b.tail, b.head))

    def _forced(self, element: Element) -> list[tuple[Bond, str, str]]:
        """Assignments the rule of ``element`` forces now; raises ``_ConflictError`` if broken."""
        kind = element.kind
        bonds = self.model.bonds_of(element.name)
        if kind.is_junction:
            return self._junction(element, bonds)
        if kind.is_two_port:
            return self._two_port(element, bonds)
        return []

    def _junction(self, j: Element, bonds: tuple[Bond, ...]) -> list[tuple[Bond, str, str]]:
        """0-junction: exactly one bond imposes effort; 1-junction: exactly one imposes flow."""
        zero = j.kind is ElementKind.ZERO
        var = "effort" if zero else "flow"
        # A bond imposes effort on the junction when its stroke is at the junction; it imposes
        # flow when its stroke is at the far end.
        deciding = [
            b for b in bonds if b.name in self.stroke and (self.stroke[b.name] == j.name) == zero
        ]
        free = [b for b in bonds if b.name not in self.stroke]
        if len(deciding) > 1:
            names = tuple(dict.fromkeys(self.origin[b.name] for b in deciding))
            kinds = {self.model.elements[n].kind for n in names}
            source = ElementKind.SE if zero else ElementKind.SF
            who = f"{var} sources" if kinds == {source} else "elements"
            listed = " and ".join(f"'{n}'" for n in names)
            raise _ConflictError(
                f"causal conflict at {j.kind.value}-junction '{j.name}': {who} {listed} "
                f"both impose {var}",
                (*names, j.name),
            )
        if deciding:
            why = self.origin[deciding[0].name]
            far = (
                [(b, b.other(j.name), why) for b in free]
                if zero
                else [(b, j.name, why) for b in free]
            )
            return far
        if len(free) == 1:
            b = free[0]
            others = [self.origin[x.name] for x in bonds if x is not b]
            return [(b, j.name if zero else b.other(j.name), others[-1])]
        if not free:
            names = tuple(dict.fromkeys(self.origin[b.name] for b in bonds))
            raise _ConflictError(
                f"causal conflict at {j.kind.value}-junction '{j.name}': no bond imposes {var} "
                f"(under-determined; all of {', '.join(map(repr, names))} demand it)",
                (*names, j.name),
            )
        return []

    def _two_port(self, tp: Element, bonds: tuple[Bond, ...]) -> list[tuple[Bond, str, str]]:
        """TF: effort in on one port, out on the other; GY: effort in on both or out on both."""
        a, b = bonds
        same = tp.kind.is_gyrator
        known = [x for x in (a, b) if x.name in self.stroke]
        if len(known) == 2:
            at_a = self.stroke[a.name] == tp.name
            at_b = self.stroke[b.name] == tp.name
            if (at_a == at_b) != same:
                o1, o2 = self.origin[a.name], self.origin[b.name]
                raise _ConflictError(
                    f"causal conflict at {tp.kind.value} '{tp.name}': its ports are driven "
                    f"inconsistently by '{o1}' and '{o2}'",
                    (o1, o2, tp.name),
                )
            return []
        if len(known) == 1:
            x = known[0]
            y = b if x is a else a
            at_x = self.stroke[x.name] == tp.name
            at_y = at_x if same else not at_x
            return [(y, tp.name if at_y else y.other(tp.name), self.origin[x.name])]
        return []


def assign_causality(model: BondGraphModel) -> CausalAssignment:
    """Assign causality by SCAP: sensors and sources, storage (integral preferred), R, the rest.

    Raises
    ------
    CausalityError
        On source conflicts, over/under-determined junctions, a nonlinear R that cannot take
        resistance causality, or a derivative-causality storage element with no rigid partner.
    """
    state = _State(model)
    elements = model.elements
    try:
        # Step 0: activated bonds (sensors) first, then sources and modulated sources (op-amps
        # are modulated effort sources); modulation never moves a stroke.
        fixed = [e for e in elements.values() if e.kind.is_sensor]
        fixed += [
            e
            for e in elements.values()
            if (e.kind.imposes_effort or e.kind.imposes_flow) and not e.kind.is_sensor
        ]
        for e in fixed:
            (b,) = model.bonds_of(e.name)
            stroke_at = b.other(e.name) if e.kind.imposes_effort else e.name
            state.assign(b, stroke_at, e.name)
        for e in elements.values():
            if e.kind.is_storage:
                state = _prefer(state, e, _integral_end(e, model))
        for e in elements.values():
            if e.kind is ElementKind.R:
                (b,) = model.bonds_of(e.name)
                if e.is_nonlinear:
                    state = _require_resistance(state, e, b)
                else:
                    state = _prefer(state, e, b.other(e.name))
        for b in model.bonds:
            if b.name not in state.stroke:
                state = _prefer_bond(state, b)
        for e in elements.values():
            state._forced(e)
    except _ConflictError as err:
        raise CausalityError(err.message, err.elements) from None
    storage = {}
    for e in elements.values():
        if e.kind.is_storage:
            (b,) = model.bonds_of(e.name)
            integral = state.stroke[b.name] == _integral_end(e, model)
            storage[e.name] = StorageCausality(e.name, integral)
    assignment = CausalAssignment(model, dict(state.stroke), storage)
    for name, s in storage.items():
        if not s.integral:
            storage[name] = StorageCausality(name, False, _rigid_partner(assignment, name))
    return CausalAssignment(model, assignment.stroke_end, storage)


def _integral_end(e: Element, model: BondGraphModel) -> str:
    """Stroke end of a storage element's bond in integral causality."""
    (b,) = model.bonds_of(e.name)
    return e.name if e.kind is ElementKind.I else b.other(e.name)


def _prefer(state: _State, e: Element, stroke_at: str) -> _State:
    """Assign ``e``'s bond with its preferred stroke if free and consistent, else the other one."""
    (b,) = state.model.bonds_of(e.name)
    if b.name in state.stroke:
        return state
    trial = state.copy()
    try:
        trial.assign(b, stroke_at, e.name)
        return trial
    except _ConflictError as first:
        trial = state.copy()
        try:
            trial.assign(b, b.other(stroke_at), e.name)
        except _ConflictError:
            raise first from None
        return trial


def _require_resistance(state: _State, e: Element, b: Bond) -> _State:
    """Give a nonlinear R resistance causality (flow in, effort out) or fail naming it."""
    wanted = b.other(e.name)
    if b.name in state.stroke and state.stroke[b.name] != wanted:
        raise _ConflictError(
            f"nonlinear R '{e.name}' is forced into conductance causality by "
            f"'{state.origin[b.name]}'; its law needs flow in, effort out",
            (e.name, state.origin[b.name]),
        )
    trial = state.copy()
    try:
        trial.assign(b, wanted, e.name)
    except _ConflictError as err:
        raise _ConflictError(
            f"nonlinear R '{e.name}' cannot take resistance causality: {err.message}",
            (e.name, *err.elements),
        ) from None
    return trial


def _prefer_bond(state: _State, b: Bond) -> _State:
    """Assign a bond left free (junction to junction) either way that is consistent."""
    trial = state.copy()
    try:
        trial.assign(b, b.head, b.tail)
        return trial
    except _ConflictError as first:
        trial = state.copy()
        try:
            trial.assign(b, b.tail, b.head)
        except _ConflictError:
            raise first from None
        return trial


def _rigid_partner(assignment: CausalAssignment, name: str) -> str:
    """The integral storage a derivative storage's power variable is a fixed multiple of.

    Walks back along the causal paths: an I's flow (a C's effort) is passed unchanged through
    1-junctions (0-junctions), scaled through TF/MTF and swapped between flow and effort through
    GY, until an integral-causality storage is reached.
    """
    model = assignment.model
    e = model.elements[name]
    (bond,) = model.bonds_of(name)
    var = "f" if e.kind is ElementKind.I else "e"
    seen: set[tuple[str, str]] = set()
    while (bond.name, var) not in seen:
        seen.add((bond.name, var))
        stroke = assignment.stroke_end[bond.name]
        det_name = stroke if var == "f" else bond.other(stroke)
        det = model.elements[det_name]
        if det.kind.is_storage and det_name != name:
            s = assignment.storage[det_name]
            if s.integral and (det.kind is ElementKind.I) == (var == "f"):
                return det_name
            break
        if det.kind.is_two_port:
            (bond,) = [b for b in model.bonds_of(det_name) if b is not bond]
            if det.kind.is_gyrator:
                var = "e" if var == "f" else "f"
            continue
        passes = (det.kind is ElementKind.ONE and var == "f") or (
            det.kind is ElementKind.ZERO and var == "e"
        )
        if not passes:
            break
        imposing = [
            b
            for b in model.bonds_of(det_name)
            if b is not bond and (assignment.stroke_end[b.name] == det_name) == (var == "e")
        ]
        if len(imposing) != 1:
            break
        bond = imposing[0]
    raise CausalityError(
        f"storage element '{name}' is in derivative causality and its "
        f"{'flow' if var == 'f' else 'effort'} is not a fixed multiple of one integral-causality "
        f"storage element's (no rigid partner to reflect it into)",
        (name,),
    )
