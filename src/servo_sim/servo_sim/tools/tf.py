"""``servo-sim tf``: transfer function of a linear bond graph, printed, as JSON or as a Bode plot.

``servo-sim tf MODEL --input NAME --output NAME`` prints the python-control ``TransferFunction``
(coefficients in descending powers of s, monic denominator); ``--loop-gain SIGNAL`` cuts the
activated bond ``SIGNAL`` open and prints the loop gain instead; ``--sweep k_i=100,200`` repeats
for several parameter values (one curve each in ``--bode``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def _assignments(texts: list[str], option: str) -> dict[str, list[float]]:
    """``name=v1,v2`` texts as ``{name: [v1, v2]}``, or a one-line error naming the option."""
    from motor_sim.bondgraph.errors import BondGraphError  # lazy: sympy only when tf runs

    out: dict[str, list[float]] = {}
    for text in texts:
        name, sep, values = text.partition("=")
        try:
            if not sep or not name:
                raise ValueError
            out[name.strip()] = [float(v) for v in values.split(",")]
        except ValueError:
            raise BondGraphError(f"{option} {text!r}: expected NAME=VALUE[,VALUE...]") from None
    return out


def _cases(args: argparse.Namespace) -> list[dict[str, float]]:
    """Parameter values of each case: the --set values, times each --sweep value."""
    from motor_sim.bondgraph.errors import BondGraphError

    fixed = {k: v[0] for k, v in _assignments(args.set, "--set").items()}
    sweep = _assignments(args.sweep, "--sweep")
    if len(sweep) > 1:
        raise BondGraphError("--sweep: give one parameter")
    if not sweep:
        return [fixed]
    ((name, values),) = sweep.items()
    return [{**fixed, name: v} for v in values]


def _bode(path: Path, curves: list[tuple[str, list[float], list[float]]], title: str) -> None:
    """Magnitude and phase of each curve on one figure."""
    import control
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 6), dpi=120)
    FigureCanvasAgg(fig)
    mag_ax, phase_ax = fig.subplots(2, 1, sharex=True)
    omega = np.logspace(-1, 5, 600)
    for label, num, den in curves:
        mag, phase, w = control.frequency_response(control.tf(num, den), omega)
        mag_ax.semilogx(w, 20 * np.log10(np.abs(mag)), label=label)
        phase_ax.semilogx(w, np.degrees(np.unwrap(phase)), label=label)
    mag_ax.set_ylabel("magnitude (dB)")
    phase_ax.set_ylabel("phase (deg)")
    phase_ax.set_xlabel("angular frequency (rad/s)")
    mag_ax.set_title(title)
    for ax in (mag_ax, phase_ax):
        ax.grid(True, which="both", alpha=0.3)
    mag_ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def cmd_tf(args: argparse.Namespace) -> int:
    """Print (and optionally draw) the transfer function(s)."""
    import control

    from motor_sim.bondgraph import BondGraphError, load_model
    from motor_sim.bondgraph.transfer import loop_gain_coefficients, transfer_coefficients

    model = load_model(args.model)
    if (args.input is None) != (args.output is None):
        raise BondGraphError("tf: give both --input and --output")
    if args.loop_gain is None and args.input is None:
        raise BondGraphError("tf: give --input and --output, or --loop-gain SIGNAL")
    kinds = []
    if args.input is not None:
        kinds.append(f"{args.input} -> {args.output}")
    if args.loop_gain is not None:
        kinds.append(f"loop gain at {args.loop_gain}")
    results = []
    for values in _cases(args):
        label = ", ".join(f"{k}={v:g}" for k, v in values.items()) or "defaults"
        for kind in kinds:
            if kind.startswith("loop gain"):
                num, den = loop_gain_coefficients(model, args.loop_gain, values)
            else:
                num, den = transfer_coefficients(model, args.input, args.output, values)
            results.append((kind, label, values, num, den))
            if not args.json:
                print(f"{model.name}: {kind} ({label})")
                print(control.tf(num, den))
    if args.json:
        if len(results) == 1 and not args.sweep:
            print(json.dumps({"num": results[0][3], "den": results[0][4]}))
        else:
            print(
                json.dumps(
                    [{"transfer": k, "values": v, "num": n, "den": d} for k, _, v, n, d in results]
                )
            )
    if args.bode:
        curves = [(f"{k} ({lbl})" if len(kinds) > 1 else lbl, n, d) for k, lbl, _, n, d in results]
        _bode(Path(args.bode), curves, f"{model.name}: " + ", ".join(kinds))
        if not args.json:
            print(f"wrote {args.bode}")
    return 0


def add_subparser(sub: argparse._SubParsersAction) -> None:
    """Register ``servo-sim tf``."""
    tf = sub.add_parser("tf", help="transfer function of a linear bond graph model")
    tf.add_argument("model", help="model file (config/models/*.yaml)")
    tf.add_argument("--input", help="input name (a source's input)")
    tf.add_argument("--output", help="output name")
    tf.add_argument("--loop-gain", metavar="SIGNAL", help="loop gain, cut at this signal")
    tf.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    tf.add_argument("--sweep", action="append", default=[], metavar="NAME=V1,V2,...")
    tf.add_argument("--json", action="store_true", help='print {"num": [...], "den": [...]}')
    tf.add_argument("--bode", metavar="PNG", help="draw the Bode plot to this file")
    tf.set_defaults(func=cmd_tf)
