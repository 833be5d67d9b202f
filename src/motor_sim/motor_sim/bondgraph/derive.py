"""Derivation of state equations from a causal bond graph: symbolic first, then numeric.

Every bond gets an effort and a flow symbol; junction laws, two-port relations and constitutive
laws form a linear system in them (nonlinear R efforts enter as opaque symbols), which sympy
solves exactly, algebraic loops included. Derivative-causality storage elements get a provisional
effort (I) or flow (C) symbol that is then solved from the differentiated rigid constraint, which
adds the reflected inertia (compliance) to its partner: an effective mass matrix.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import sympy as sp

from motor_sim import model_cache
from motor_sim.bondgraph.causality import CausalAssignment, assign_causality
from motor_sim.bondgraph.elements import (
    Bond,
    BondGraphModel,
    Element,
    ElementKind,
    InitialKind,
    OutputKind,
    ResistorLaw,
    SourceRole,
)
from motor_sim.bondgraph.errors import BondGraphError, CausalityError
from motor_sim.bondgraph.expressions import parse_expression
from motor_sim.statespace import NonlinearResistor, StateEquations

FLOW = sp.Symbol("flow", real=True)


@dataclass(frozen=True)
class SymbolicResistor:
    """A nonlinear R: ``effort = law(flow)`` with ``flow`` linear in states and inputs."""

    name: str
    effort: sp.Symbol
    flow: sp.Expr
    law: sp.Expr
    coulomb_level: sp.Expr | None


@dataclass(frozen=True)
class Modulation:
    """A nonlinear signal term: ``symbol = expression(x, u, other modulations, R efforts)``.

    It stands for a signal-modulated modulus (MTF/MGY) or a nonlinear MSe/MSf expression; the
    linear bond equations are solved with it as an opaque symbol and it is substituted after.
    """

    symbol: sp.Symbol
    element: str
    expression: sp.Expr


@dataclass(frozen=True, eq=False)
class SymbolicEquations:
    """State equations in sympy form: ``x' = rhs(x, u, r)``, ``y = outputs(x, u, r)``.

    ``r`` are the efforts of the nonlinear resistors (``resistors[k].effort``); ``closed_rhs``
    has them replaced by their laws. Parameters appear as real symbols named as in the model.
    """

    model: BondGraphModel
    causality: CausalAssignment
    parameters: dict[str, sp.Symbol]
    states: tuple[sp.Symbol, ...]
    inputs: tuple[sp.Symbol, ...]
    resistors: tuple[SymbolicResistor, ...]
    rhs: sp.Matrix
    outputs: dict[str, sp.Expr]
    state_units: dict[str, str]
    signals: dict[str, sp.Expr] = dataclasses.field(default_factory=dict)
    modulations: tuple[Modulation, ...] = ()
    #: Every modulation and nonlinear R effort with its expression (in states, inputs and the
    #: entries before it), in an order that evaluates them one after the other.
    evaluation: tuple[tuple[sp.Symbol, sp.Expr], ...] = ()
    initial: dict[sp.Symbol, sp.Expr] = dataclasses.field(default_factory=dict)
    #: Effort and flow of every bond in states, inputs, R efforts and modulations (for power).
    bond_variables: dict[str, tuple[sp.Expr, sp.Expr]] = dataclasses.field(default_factory=dict)

    @property
    def is_linear_form(self) -> bool:
        """Whether the equations fit ``x' = Ax + Bu + G r(Fx + Hu)`` (no nonlinear modulation)."""
        return not self.modulations

    def closed(self, expr: sp.Expr) -> sp.Expr:
        """``expr`` with every modulation and nonlinear R effort replaced: a function of x, u."""
        for res in self.resistors:
            expr = expr.subs(res.effort, res.law.subs(FLOW, res.flow))
        for mod in reversed(self.modulations):
            expr = expr.subs(mod.symbol, mod.expression)
            for res in self.resistors:
                expr = expr.subs(res.effort, res.law.subs(FLOW, res.flow))
        return expr

    @property
    def closed_rhs(self) -> sp.Matrix:
        """``rhs`` with each nonlinear effort replaced by its law of the flow."""
        return self.rhs.subs(self._closures())

    def closed_outputs(self) -> dict[str, sp.Expr]:
        """``outputs`` with each nonlinear effort replaced by its law of the flow."""
        subs = self._closures()
        return {k: v.subs(subs) for k, v in self.outputs.items()}

    def _closures(self) -> dict[sp.Symbol, sp.Expr]:
        """Nonlinear effort symbol -> law(flow expression)."""
        return {r.effort: r.law.subs(FLOW, r.flow) for r in self.resistors}

    @functools.cached_property
    def matrices(self) -> dict[str, sp.Matrix]:
        """Symbolic ``A, B, G, C, D, E, F, H`` of ``x' = Ax + Bu + Gr``, ``y = Cx + Du + Er``."""
        x, u = sp.Matrix(self.states), sp.Matrix(self.inputs)
        r = sp.Matrix([res.effort for res in self.resistors])
        y = sp.Matrix(list(self.outputs.values()))
        flows = sp.Matrix([res.flow for res in self.resistors])

        def jac(m: sp.Matrix, v: sp.Matrix) -> sp.Matrix:
            # An empty side (a model without nonlinear resistors) has an empty Jacobian.
            return m.jacobian(v) if len(v) and len(m) else sp.zeros(len(m), len(v))

        return {
            "A": jac(self.rhs, x),
            "B": jac(self.rhs, u),
            "G": jac(self.rhs, r),
            "C": jac(y, x),
            "D": jac(y, u),
            "E": jac(y, r),
            "F": jac(flows, x),
            "H": jac(flows, u),
        }


def _sym(name: str) -> sp.Symbol:
    """Real symbol."""
    return sp.Symbol(name, real=True)


def _ports(model: BondGraphModel, element: str) -> tuple[Bond, Bond]:
    """Port 1 (bond pointing in) and port 2 (bond pointing out) of a two-port."""
    bonds = model.bonds_of(element)
    (p1,) = [b for b in bonds if b.head == element]
    (p2,) = [b for b in bonds if b.tail == element]
    return p1, p2


@functools.lru_cache(maxsize=32)
def derive_symbolic(model: BondGraphModel) -> SymbolicEquations:
    """Symbolic state equations of ``model`` (cached per model object, and on disk by the
    model's content: :mod:`motor_sim.model_cache`; a bond-graph controller's start-up spent
    most of its second deriving these with sympy's linsolve).

    Raises
    ------
    CausalityError
        If causality cannot be assigned or a derivative storage cannot be reflected.
    BondGraphError
        If a nonlinear R's flow or an output is not linear in states and inputs.
    """
    text = repr(model)
    if " at 0x" in text:  # an object without a stable repr: no content key, derive here
        return _derive_symbolic(model)
    sym = model_cache.cached(
        "symbolic", model_cache.key(text), functools.partial(_derive_symbolic, model)
    )
    # A stored entry holds its own copy of the model; give it this one (models compare and
    # hash by identity, and the caches keyed on them must see the caller's).
    return sym if sym.model is model else dataclasses.replace(sym, model=model)


def _derive_symbolic(model: BondGraphModel) -> SymbolicEquations:
    """The derivation itself (sympy), behind the caches of :func:`derive_symbolic`."""
    causality = assign_causality(model)
    params = model.symbols()
    e = {b.name: _sym(f"e_{b.name}") for b in model.bonds}
    f = {b.name: _sym(f"f_{b.name}") for b in model.bonds}
    states: list[sp.Symbol] = []
    units: dict[str, str] = {}
    inputs = [_sym(src.input_name or src.name) for src in model.sources()]
    input_of = {src.name: sym for src, sym in zip(model.sources(), inputs, strict=True)}
    inputs += [_sym(name) for name in model.signal_inputs]
    nl_effort: dict[str, sp.Symbol] = {}
    pseudo: dict[str, sp.Symbol] = {}
    dx: dict[sp.Symbol, sp.Expr] = {}
    eqs: list[sp.Expr] = []
    sig = {name: _sym(name) for name in model.signal_names()}
    modulated = set(sig.values()) | set(inputs)
    mods: dict[sp.Symbol, tuple[str, sp.Expr]] = {}
    bonds_by_name = {b.name: b for b in model.bonds}

    def bond_of(target: str) -> Bond:
        return bonds_by_name.get(target) or model.bonds_of(target)[0]

    def opaque(name: str, expr: sp.Expr, linear_ok: bool) -> sp.Expr:
        """``expr`` itself if linear in signals and inputs (and allowed), else a new symbol."""
        if linear_ok and _is_linear(expr, modulated):
            return expr
        z = _sym(f"z_{name}")
        mods[z] = (name, expr)
        return z

    for spec in model.signals:
        if spec.kind is OutputKind.INTEGRAL_OF_FLOW:
            states.append(sig[spec.name])
            dx[sig[spec.name]] = f[bond_of(spec.target).name]
            units[spec.name] = "integral of flow (signal)"
        elif spec.kind is OutputKind.EXPRESSION:
            expr = parse_expression(spec.target, {**params, **sig, **_named(inputs)})
            eqs.append(sig[spec.name] - opaque(spec.name, expr, True))
        else:
            var = e if spec.kind is OutputKind.EFFORT else f
            eqs.append(sig[spec.name] - var[bond_of(spec.target).name])

    for el in model.elements.values():
        bonds = model.bonds_of(el.name)
        k = el.kind
        if k.is_junction:
            eqs.extend(_junction_equations(el, bonds, e, f))
            continue
        if k.is_two_port:
            p1, p2 = _ports(model, el.name)
            m = el.modulus
            if m.free_symbols & modulated:
                m = opaque(el.name, m, False)
            if k.is_gyrator:
                eqs += [e[p1.name] - m * f[p2.name], e[p2.name] - m * f[p1.name]]
            else:
                eta = el.efficiency if el.efficiency is not None else sp.Integer(1)
                eqs += [f[p1.name] - m * f[p2.name], e[p2.name] - eta * m * e[p1.name]]
            continue
        (b,) = bonds
        s = 1 if b.head == el.name else -1  # element flow (power in) = s * bond flow
        eb, fb = e[b.name], f[b.name]
        if k is ElementKind.SE:
            eqs.append(eb - input_of[el.name])
        elif k is ElementKind.SF:
            eqs.append(fb - input_of[el.name])
        elif k is ElementKind.MSE:
            eqs.append(eb - opaque(el.name, el.expression, True))
        elif k is ElementKind.MSF:
            eqs.append(fb - opaque(el.name, el.expression, True))
        elif k is ElementKind.DE:
            eqs += [fb, sig[el.name] - eb]
        elif k is ElementKind.DF:
            eqs += [eb, sig[el.name] - fb]
        elif k is ElementKind.OPAMP:
            diff = e[bond_of(el.minus).name] - (e[bond_of(el.plus).name] if el.plus else 0)
            # Ideal: the nullator (zero input voltage, zero input current) and a free output,
            # which is the limit G -> oo of e_out = -G (e_minus - e_plus).
            eqs.append(diff if el.ideal else eb + el.modulus * diff)
        elif k is ElementKind.R:
            if el.is_nonlinear:
                if not causality.resistance_causality(el.name):
                    raise CausalityError(
                        f"nonlinear R '{el.name}' is in conductance causality; its law needs "
                        "flow in, effort out",
                        (el.name,),
                    )
                nl_effort[el.name] = _sym(f"e_{el.name}")
                eqs.append(eb - nl_effort[el.name])
            else:
                eqs.append(eb - el.modulus * s * fb)
        elif k.is_storage:
            storage = causality.storage[el.name]
            if storage.integral:
                if k is ElementKind.I:
                    x = _sym(f"p_{el.name}")
                    eqs.append(s * fb - x / el.modulus)
                    dx[x] = eb
                    units[x.name] = "momentum (effort * s)"
                else:
                    x = _sym(f"q_{el.name}")
                    eqs.append(eb - x / el.modulus)
                    dx[x] = s * fb
                    units[x.name] = "displacement (flow * s)"
                states.append(x)
            else:
                pseudo[el.name] = _sym(f"w_{el.name}")
                eqs.append((eb if k is ElementKind.I else s * fb) - pseudo[el.name])

    unknowns = [e[b.name] for b in model.bonds] + [f[b.name] for b in model.bonds]
    unknowns += [v for v in sig.values() if v not in states]
    try:
        solution = _solve(eqs, unknowns, model)
    except BondGraphError:
        ideal = tuple(
            n for n, x in model.elements.items() if x.kind is ElementKind.OPAMP and x.ideal
        )
        if not ideal:
            raise
        storages = tuple(n for n, x in model.elements.items() if x.kind.is_storage)
        raise CausalityError(
            f"model '{model.name}': in the ideal limit of op-amp(s) {', '.join(ideal)} a storage "
            f"element ({', '.join(storages)}) is in derivative causality: its state is fixed by "
            "the inputs (add a series resistor, or give the op-amp a finite gain)",
            (*ideal, *storages),
        ) from None
    dx = {x: sp.expand(v.subs(solution)) for x, v in dx.items()}
    _reflect(model, causality, pseudo, solution, dx, states, inputs, f, e)

    def flow_of(b: Bond) -> sp.Expr:
        return sp.expand(solution[f[b.name]])

    resistors = []
    r_syms = set(nl_effort.values())
    for name, sym in nl_effort.items():
        el = model.elements[name]
        (b,) = model.bonds_of(name)
        s = 1 if b.head == name else -1
        flow = flow_of(b) * s
        loop = sorted(str(v) for v in flow.free_symbols & r_syms)
        if loop and not mods:
            raise BondGraphError(
                f"flow of nonlinear R '{name}' depends on nonlinear effort(s) {', '.join(loop)}: "
                "an algebraic loop through a nonlinear law is not supported"
            )
        resistors.append(_resistor(el, sym, flow))
    signal_subs = {v: sp.expand(solution[v]) for v in sig.values() if v in solution}
    modulations, evaluation = _order_modulations(model, mods, signal_subs, resistors)

    outputs, extra_states = _outputs(model, solution, e, f, params, sig, inputs)
    for x, rate in extra_states.items():
        states.append(x)
        dx[x] = rate
        units[x.name] = "integral of flow"
    variables = [*states, *inputs, *r_syms, *(m.symbol for m in modulations)]
    rhs = sp.Matrix([_tidy(sp.expand(dx[x].subs(signal_subs)), variables) for x in states])
    outputs = {k: _tidy(v, variables) for k, v in outputs.items()}
    signals = {spec: _tidy(signal_subs.get(sym, sym), variables) for spec, sym in sig.items()}
    result = SymbolicEquations(
        model=model,
        causality=causality,
        parameters=params,
        states=tuple(states),
        inputs=tuple(inputs),
        resistors=tuple(resistors),
        rhs=rhs,
        outputs=outputs,
        state_units=units,
        signals=signals,
        modulations=modulations,
        evaluation=evaluation,
        initial=_initial_states(model, causality, states, params),
        bond_variables={
            b.name: (solution[e[b.name]].subs(signal_subs), solution[f[b.name]].subs(signal_subs))
            for b in model.bonds
        },
    )
    if result.is_linear_form:
        _check_linear(result)
    return result


def _named(symbols: list[sp.Symbol]) -> dict[str, sp.Symbol]:
    """Symbols by name."""
    return {str(v): v for v in symbols}


def _is_linear(expr: sp.Expr, variables: set[sp.Symbol]) -> bool:
    """Whether ``expr`` is affine in ``variables`` (coefficients free of them)."""
    used = expr.free_symbols & variables
    try:
        return all(not (sp.diff(expr, v).free_symbols & variables) for v in used) and not any(
            isinstance(a, sp.Piecewise | sp.Heaviside | sp.Min | sp.Max | sp.sign | sp.Abs)
            and a.free_symbols & variables
            for a in sp.preorder_traversal(expr)
        )
    except (TypeError, ValueError):
        return False


def _order_modulations(
    model: BondGraphModel,
    mods: dict[sp.Symbol, tuple[str, sp.Expr]],
    signal_subs: Mapping[sp.Symbol, sp.Expr],
    resistors: list[SymbolicResistor],
) -> tuple[tuple[Modulation, ...], tuple[tuple[sp.Symbol, sp.Expr], ...]]:
    """Modulations in evaluation order, and every nonlinear node with its expression.

    A cycle among them is an algebraic loop through a nonlinear modulation, which has no
    explicit solution: a ``CausalityError`` naming the elements.
    """
    exprs = {z: sp.expand(sp.sympify(expr).subs(signal_subs)) for z, (_, expr) in mods.items()}
    effort_of = {r.effort: r for r in resistors}
    owner = {z: name for z, (name, _) in mods.items()} | {r.effort: r.name for r in resistors}

    def deps(node: sp.Symbol) -> set[sp.Symbol]:
        expr = exprs[node] if node in exprs else effort_of[node].flow
        return expr.free_symbols & set(owner)

    order: list[sp.Symbol] = []
    mark: dict[sp.Symbol, int] = {}

    def visit(node: sp.Symbol, path: list[sp.Symbol]) -> None:
        if mark.get(node) == 2:
            return
        if mark.get(node) == 1:
            cycle = path[path.index(node) :]
            names = tuple(dict.fromkeys(owner[c] for c in cycle))
            raise CausalityError(
                f"model '{model.name}': algebraic loop through a nonlinear modulation: "
                f"{' -> '.join(names)} -> {names[0]} (no storage in integral causality breaks it)",
                names,
            )
        mark[node] = 1
        for d in sorted(deps(node), key=str):
            visit(d, [*path, node])
        mark[node] = 2
        order.append(node)

    for node in sorted(owner, key=str):
        visit(node, [])
    laws = {r.effort: r.law.subs(FLOW, r.flow) for r in resistors}
    evaluation = tuple((node, exprs[node] if node in exprs else laws[node]) for node in order)
    return tuple(Modulation(z, mods[z][0], exprs[z]) for z in order if z in exprs), evaluation


def _initial_states(
    model: BondGraphModel,
    causality: CausalAssignment,
    states: list[sp.Symbol],
    params: Mapping[str, sp.Symbol],
) -> dict[sp.Symbol, sp.Expr]:
    """Initial state expressions from ``initial:`` (q = C e, p = I f); unnamed states start at 0."""
    out: dict[sp.Symbol, sp.Expr] = {}
    for name, ic in model.initial.items():
        el = model.elements[name]
        if not causality.storage[name].integral:
            raise BondGraphError(
                f"model '{model.name}': initial condition of '{name}', which is in derivative "
                "causality (its state is its partner's)"
            )
        x = _sym(f"{'p' if el.kind is ElementKind.I else 'q'}_{name}")
        value = ic.value if ic.kind is InitialKind.STATE else el.modulus * ic.value
        out[x] = value
    return {x: out[x] for x in states if x in out}


def _junction_equations(
    j: Element, bonds: tuple[Bond, ...], e: Mapping[str, sp.Symbol], f: Mapping[str, sp.Symbol]
) -> list[sp.Expr]:
    """0-junction: equal efforts, flows sum to zero; 1-junction: the dual."""
    common, summed = (e, f) if j.kind is ElementKind.ZERO else (f, e)
    first = bonds[0].name
    eqs = [common[b.name] - common[first] for b in bonds[1:]]
    eqs.append(sp.Add(*[(1 if b.head == j.name else -1) * summed[b.name] for b in bonds]))
    return eqs


def _solve(
    eqs: list[sp.Expr], unknowns: list[sp.Symbol], model: BondGraphModel
) -> dict[sp.Symbol, sp.Expr]:
    """Unique solution of the linear bond equations, or an error if singular."""
    sol = sp.linsolve(eqs, unknowns)
    if not sol:
        raise BondGraphError(f"model '{model.name}': bond equations are inconsistent")
    (values,) = sol
    mapping = dict(zip(unknowns, values, strict=True))
    free = sorted({str(s) for v in values for s in v.free_symbols} & {str(u) for u in unknowns})
    if free:
        raise BondGraphError(
            f"model '{model.name}': bond equations are under-determined (free: {', '.join(free)})"
        )
    return mapping


def _reflect(
    model: BondGraphModel,
    causality: CausalAssignment,
    pseudo: dict[str, sp.Symbol],
    solution: dict[sp.Symbol, sp.Expr],
    dx: dict[sp.Symbol, sp.Expr],
    states: list[sp.Symbol],
    inputs: list[sp.Symbol],
    f: Mapping[str, sp.Symbol],
    e: Mapping[str, sp.Symbol],
) -> None:
    """Solve the derivative storages' provisional variables and substitute them (in place).

    For a derivative I, ``e = L d(flow)/dt`` where ``flow = a . x`` rigidly, so
    ``e = L a . x'``; together these are linear equations in the provisional efforts.
    """
    if not pseudo:
        return
    eqs = []
    state_vec = sp.Matrix(states)
    rate_vec = sp.Matrix([dx[x] for x in states])
    for name, w in pseudo.items():
        el = model.elements[name]
        (b,) = model.bonds_of(name)
        s = 1 if b.head == name else -1
        tied = sp.expand(
            solution[f[b.name]] * s if el.kind is ElementKind.I else solution[e[b.name]]
        )
        bad = sorted(str(v) for v in tied.free_symbols - set(states) - set(_params(model)))
        if bad:
            raise CausalityError(
                f"storage element '{name}' is in derivative causality but its "
                f"{'flow' if el.kind is ElementKind.I else 'effort'} depends on {', '.join(bad)}, "
                f"not only on states (partner '{causality.storage[name].reflected_into}')",
                (name,),
            )
        grad = sp.Matrix([tied]).jacobian(state_vec)
        eqs.append(w - el.modulus * (grad * rate_vec)[0])
    sol = sp.linsolve(eqs, list(pseudo.values()))
    if not sol:
        raise CausalityError(
            f"derivative-causality storage {', '.join(pseudo)} cannot be reflected (singular "
            "effective mass)",
            tuple(pseudo),
        )
    (values,) = sol
    subs = dict(zip(pseudo.values(), values, strict=True))
    for x in list(dx):
        dx[x] = sp.expand(dx[x].subs(subs))
    for k in list(solution):
        solution[k] = sp.expand(solution[k].subs(subs))


def _params(model: BondGraphModel) -> list[sp.Symbol]:
    """Parameter symbols."""
    return list(model.symbols().values())


def _resistor(el: Element, effort: sp.Symbol, flow: sp.Expr) -> SymbolicResistor:
    """Symbolic description of a nonlinear R element."""
    if el.law is ResistorLaw.COULOMB:
        return SymbolicResistor(el.name, effort, flow, el.modulus * sp.sign(FLOW), el.modulus)
    assert el.law_expression is not None
    return SymbolicResistor(el.name, effort, flow, el.law_expression, None)


def _outputs(
    model: BondGraphModel,
    solution: Mapping[sp.Symbol, sp.Expr],
    e: Mapping[str, sp.Symbol],
    f: Mapping[str, sp.Symbol],
    params: Mapping[str, sp.Symbol],
    sig: Mapping[str, sp.Symbol],
    inputs: list[sp.Symbol],
) -> tuple[dict[str, sp.Expr], dict[sp.Symbol, sp.Expr]]:
    """Output expressions and the extra states that integrals of flow add."""
    bonds = {b.name: b for b in model.bonds}
    raw: dict[str, sp.Expr] = {}
    extra: dict[sp.Symbol, sp.Expr] = {}
    pending: dict[str, str] = {}
    for out in model.outputs:
        if out.kind is OutputKind.EXPRESSION:
            pending[out.name] = out.target
            continue
        bond = bonds.get(out.target) or model.bonds_of(out.target)[0]
        var = e if out.kind is OutputKind.EFFORT else f
        value = sp.expand(solution[var[bond.name]])
        if out.kind is OutputKind.INTEGRAL_OF_FLOW:
            x = _sym(out.name)
            extra[x] = value
            value = x
        raw[out.name] = value
    names = {o.name: _sym(o.name) for o in model.outputs}
    for _ in range(len(pending) + 1):
        for name, text in list(pending.items()):
            others = {k: v for k, v in names.items() if k != name}
            expr = parse_expression(text, {**params, **sig, **_named(inputs), **others})
            used = {str(s) for s in expr.free_symbols} & set(names)
            if used <= set(raw):
                expr = expr.subs({v: solution.get(v, v) for v in sig.values()})
                raw[name] = sp.expand(expr.subs({names[k]: raw[k] for k in used}))
                del pending[name]
    if pending:
        raise BondGraphError(
            f"model '{model.name}': output expression(s) {', '.join(pending)} refer to each other "
            "in a cycle"
        )
    ordered = {o.name: raw[o.name] for o in model.outputs}
    return ordered, extra


def _tidy(expr: sp.Expr, variables: list[sp.Symbol]) -> sp.Expr:
    """Linear combination of ``variables`` with each coefficient factored, for reading."""
    expr = sp.expand(expr)
    terms = []
    for v in variables:
        c = expr.coeff(v)
        if c != 0:
            terms.append(sp.factor(c) * v)
            expr = sp.expand(expr - c * v)
    if expr != 0:
        terms.append(sp.factor(expr))
    return sp.Add(*terms)


def _check_linear(eqs: SymbolicEquations) -> None:
    """Every rhs and output entry must be linear in states, inputs and nonlinear efforts."""
    variables = [*eqs.states, *eqs.inputs, *(r.effort for r in eqs.resistors)]
    vs = set(variables)
    named = [(str(x), v) for x, v in zip(eqs.states, eqs.rhs, strict=True)]
    named += [(k, v) for k, v in eqs.outputs.items()]
    for name, expr in named:
        for v in variables:
            if sp.diff(expr, v).free_symbols & vs:
                raise BondGraphError(
                    f"model '{eqs.model.name}': '{name}' is not linear in states and inputs"
                )


@dataclass(frozen=True)
class _Coulomb:
    """``level * sign(flow)``, a picklable law with a readable repr."""

    level: float

    def __call__(self, flow: np.ndarray) -> np.ndarray:
        return self.level * np.sign(flow)


def derive(model: BondGraphModel, values: Mapping[str, float] | None = None) -> StateEquations:
    """Numeric state equations of ``model`` at parameter ``values`` (defaults where omitted).

    Raises
    ------
    BondGraphError
        For unknown parameter names or values outside their ranges (the message names them).
    """
    resolved = model.resolve_values(values)
    sym = derive_symbolic(model)
    if not sym.is_linear_form:
        names = ", ".join(sorted({m.element for m in sym.modulations}))
        raise BondGraphError(
            f"model '{model.name}' has nonlinear signal modulation ({names}): it has no "
            "x' = Ax + Bu + G r(Fx + Hu) form; use motor_sim.bondgraph.general.derive_general"
        )
    numeric = _numeric_matrices(sym)
    args = [resolved[n] for n in sym.parameters]
    mats = {
        k: np.zeros(shape) if 0 in shape else np.asarray(fn(*args), dtype=float).reshape(shape)
        for k, (fn, shape) in numeric.items()
    }
    subs = {sym.parameters[n]: v for n, v in resolved.items()}
    resistors = []
    for k, (r, level_fn) in enumerate(zip(sym.resistors, _numeric_levels(sym), strict=True)):
        law: Callable[[np.ndarray], np.ndarray]
        level = None
        if level_fn is not None:
            level = float(level_fn(*args))
            law = _Coulomb(level)
        else:
            law = sp.lambdify(FLOW, r.law.subs(subs), "numpy")
        resistors.append(
            NonlinearResistor(
                name=r.name,
                law=law,
                flow_state=mats["F"][k].copy(),
                flow_input=mats["H"][k].copy(),
                effort_gain=mats["G"][:, k].copy(),
                coulomb_level=level,
            )
        )
    defaults = model.input_defaults()
    return StateEquations(
        command_input=_command_input(model),
        state_names=tuple(str(x) for x in sym.states),
        input_names=tuple(str(u) for u in sym.inputs),
        output_names=tuple(sym.outputs),
        A=mats["A"],
        B=mats["B"],
        C=mats["C"],
        D=mats["D"],
        nonlinear=tuple(resistors),
        output_nonlinear_gain=mats["E"] if resistors else None,
        input_defaults=defaults,
        initial_state=(
            np.array(
                [float(sym.initial[x].subs(subs)) if x in sym.initial else 0.0 for x in sym.states]
            )
            if sym.initial
            else None
        ),
    )


def _command_input(model: BondGraphModel) -> str:
    """Input a plant command drives: the first ``command`` source, else the first ``reference``
    source (a closed-loop model run as the plant), else ``voltage``."""
    for role in (SourceRole.COMMAND, SourceRole.REFERENCE):
        for src in model.sources():
            if src.role is role:
                return str(src.input_name)
    return "voltage"


@functools.lru_cache(maxsize=32)
def _numeric_levels(sym: SymbolicEquations) -> tuple[Callable[..., object] | None, ...]:
    """Compiled parameter -> Coulomb level of each resistor (None: a static law), as for the
    matrices: a sympy ``subs`` per derivation was most of a Monte-Carlo set-up."""
    params = list(sym.parameters.values())
    return tuple(
        None if r.coulomb_level is None else sp.lambdify(params, r.coulomb_level, "math")
        for r in sym.resistors
    )


@functools.lru_cache(maxsize=32)
def _numeric_matrices(
    sym: SymbolicEquations,
) -> dict[str, tuple[Callable[..., object], tuple[int, int]]]:
    """Compiled parameter -> matrix functions (plain float arithmetic, no sympy at run time)."""
    params = list(sym.parameters.values())
    return {k: (sp.lambdify(params, m, "numpy"), m.shape) for k, m in sym.matrices.items()}
