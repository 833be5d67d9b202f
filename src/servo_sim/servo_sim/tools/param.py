"""``servo-sim param list|get|set``: read and change the parameters of a running node.

A small stand-in for ``ros2 param`` (there is no ``ros2`` CLI in the venv) built on rclpy's
:class:`rclpy.parameter_client.AsyncParameterClient`, i.e. the node's ``~/list_parameters``,
``~/get_parameters``, ``~/set_parameters`` and ``~/describe_parameters`` services. It joins the
ROS graph of the current environment (``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE``);
``--domain-id`` overrides the domain.

Exit codes: 0 success; 1 the node rejected a ``set`` (its reason is printed verbatim); 2 a user
error (no such node on the domain, unknown parameter, unparsable value), one line on stderr.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from typing import Any

import yaml

from motor_sim import fast_yaml
from servo_sim.cli_options import domain_id, positive_float
from servo_sim.errors import ServoSimError

USER_ERROR = 2
REJECTED = 1


class ParamToolError(ServoSimError):
    """A user error: the message is printed as one line and the exit code is 2."""


#: s to wait for a node: the tool is a new DDS participant, and on a loaded two-core machine
#: discovery alone was seen to take over 5 s.
DEFAULT_TIMEOUT = 10.0


def add_subparser(subparsers: Any) -> None:
    """Add ``param`` (with ``list``, ``get``, ``set``) to an argparse subparsers object."""
    param = subparsers.add_parser(
        "param",
        help="list, get or set the parameters of a running node",
        description="Read and change the parameters of a running node (like ros2 param).",
    )
    actions = param.add_subparsers(dest="param_action", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("node", help="node name, e.g. smc_controller or /ns/node")
        p.add_argument(
            "--timeout",
            type=positive_float,
            default=DEFAULT_TIMEOUT,
            help=f"seconds to wait for the node to answer (default {DEFAULT_TIMEOUT:g})",
        )
        p.add_argument(
            "--domain-id",
            type=domain_id,
            default=None,
            help="ROS domain id (default: ROS_DOMAIN_ID of the environment, else 0)",
        )
        p.set_defaults(func=run)

    lister = actions.add_parser("list", help="print the node's parameter names")
    common(lister)
    lister.add_argument(
        "--describe", action="store_true", help="also print type, description and ranges"
    )
    getter = actions.add_parser("get", help="print a parameter's value (as YAML)")
    common(getter)
    getter.add_argument("name", help="parameter name")
    setter = actions.add_parser("set", help="set a parameter; VALUE is parsed as YAML")
    common(setter)
    setter.add_argument("name", help="parameter name")
    setter.add_argument(
        "value", help="YAML value: 1.0 double, 5 int, true bool, [a, b] list, .inf, '\"5\"' string"
    )


def run(args: argparse.Namespace) -> int:
    """Entry point of ``servo-sim param``: returns the exit code, never raises a user error."""
    try:
        value = parse_value(args.value) if args.param_action == "set" else None
        with Session(args.node, args.timeout, args.domain_id) as session:
            if args.param_action == "list":
                return _list(session, args.describe)
            if args.param_action == "get":
                print(format_value(session.get(args.name)))
                return 0
            return _set(session, args.name, value)
    except ParamToolError as err:
        print(f"servo-sim param: {err}", file=sys.stderr)
        return USER_ERROR


def parse_value(text: str) -> Any:
    """Parse a command-line VALUE as YAML (``1.0`` float, ``5`` int, ``true``, ``[a, b]``, .inf)."""
    try:
        value = fast_yaml.safe_load(text)
    except yaml.YAMLError as err:
        problem = " ".join(str(err).split())
        raise ParamToolError(f"value {text!r} is not valid YAML ({problem})") from err
    if value is None:
        raise ParamToolError(f"value {text!r} is empty/null; a parameter needs a value")
    if isinstance(value, dict):
        raise ParamToolError(f"value {text!r} is a mapping; parameters hold scalars or lists")
    if isinstance(value, list):
        if any(isinstance(v, (list, dict)) or v is None for v in value):
            raise ParamToolError(f"value {text!r}: list items must be scalars")
        kinds = {_kind(v) for v in value}
        if kinds == {"int", "float"}:
            value = [float(v) for v in value]
        elif len(kinds) > 1:
            raise ParamToolError(f"value {text!r}: list items must all have one type")
    return value


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "int"
    if isinstance(value, float):
        return "float"
    return type(value).__name__


def format_value(value: Any) -> str:
    """A parameter value as one line of YAML (what ``set`` accepts back)."""
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, (bytes, bytearray)):
        return "[" + ", ".join(str(b) for b in value) + "]"
    text = yaml.safe_dump(value, default_flow_style=True, width=math.inf).strip()
    return text.removesuffix("...").strip()


def _float(value: float) -> str:
    if math.isnan(value):
        return ".nan"
    if math.isinf(value):
        return ".inf" if value > 0 else "-.inf"
    return repr(value)


class Session:
    """A private rclpy context with one node and a parameter client of the remote node.

    Discovery and the calls share one ``timeout``; :meth:`renew` gives a session kept open
    for many calls (the lab's, one per ROS run) a fresh one.
    """

    def __init__(self, node_name: str, timeout: float, domain_id: int | None) -> None:
        self.node_name = node_name
        self.timeout = timeout
        self.domain_id = domain_id
        self._names: list[str] | None = None

    def __enter__(self) -> Session:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.signals import SignalHandlerOptions

        remote = self.node_name if self.node_name.startswith("/") else f"/{self.node_name}"
        self.context = Context()
        kwargs: dict[str, Any] = {"context": self.context}
        if self.domain_id is not None:
            kwargs["domain_id"] = self.domain_id
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO, **kwargs)
        try:
            self.node = rclpy.create_node(
                "servo_sim_param", context=self.context, start_parameter_services=False
            )
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
            self.client = AsyncParameterClient(self.node, remote)
            self._deadline = time.monotonic() + self.timeout
            # AsyncParameterClient.wait_for_services polls every 0.25 s; discovery is faster.
            while not self.client.services_are_ready():
                if time.monotonic() > self._deadline:
                    raise self._no_answer()
                time.sleep(0.01)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        import rclpy

        from motor_sim.ros.executors import release

        node = getattr(self, "node", None)
        if node is not None:
            release(self.executor, node)
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def renew(self) -> None:
        """Start the timeout afresh (for the next call of a long-lived session)."""
        self._deadline = time.monotonic() + self.timeout

    def _no_answer(self) -> ParamToolError:
        domain = self.context.get_domain_id()
        return ParamToolError(
            f"no node {self.node_name!r} answered on domain {domain} within {self.timeout:g} s"
            f" ({self._graph_seen()})"
        )

    def _graph_seen(self) -> str:
        """What discovery found: tells a wrong name or domain from a node that does not answer."""
        node = getattr(self, "node", None)
        seen = [] if node is None else sorted(set(node.get_node_names()) - {node.get_name()})
        if self.node_name.lstrip("/") in seen:
            return "the node is there; its parameter services did not answer"
        return f"nodes seen: {', '.join(seen)}" if seen else "no node seen"

    def call(self, request: Callable[[], Any]) -> Any:
        """Send a request, again while it goes unanswered, until the session's timeout."""
        from motor_sim.ros.service_calls import call_resending

        remaining = max(self._deadline - time.monotonic(), 0.0) + 1.0
        result = call_resending(request, self._spin_until, remaining)
        if result is None:
            raise self._no_answer()
        return result

    def _spin_until(self, futures: list[Any], until: float) -> None:
        while not any(f.done() for f in futures):
            left = until - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def names(self) -> list[str]:
        if self._names is None:
            self._names = sorted(self.call(self.client.list_parameters).result.names)
        return self._names

    def check(self, name: str) -> None:
        if name not in self.names():
            raise ParamToolError(
                f"node {self.node_name!r} has no parameter {name!r} "
                f"(parameters: {', '.join(self.names())})"
            )

    def get_msg(self, name: str) -> Any:
        self.check(name)
        values = self.call(lambda: self.client.get_parameters([name])).values
        if len(values) != 1:
            raise ParamToolError(f"node {self.node_name!r} returned no value for {name!r}")
        return values[0]

    def get(self, name: str) -> Any:
        from rclpy.parameter import parameter_value_to_python

        return parameter_value_to_python(self.get_msg(name))

    def describe(self, names: list[str]) -> list[Any]:
        return list(self.call(lambda: self.client.describe_parameters(names)).descriptors)

    def set(self, param: Any) -> Any:
        """Send one Parameter (:func:`coerced_parameter`); the node's SetParametersResult."""
        return self.call(lambda: self.client.set_parameters([param])).results[0]


def _list(session: Session, describe: bool) -> int:
    names = session.names()
    if not describe:
        for name in names:
            print(name)
        return 0
    for d in session.describe(names):
        print(describe_line(d))
    return 0


_TYPE_NAMES = {
    0: "not set",
    1: "bool",
    2: "integer",
    3: "double",
    4: "string",
    5: "byte[]",
    6: "bool[]",
    7: "integer[]",
    8: "double[]",
    9: "string[]",
}


def describe_line(d: Any) -> str:
    """``name (type): description [range] [read-only]`` of a ParameterDescriptor."""
    parts = [f"{d.name} ({_TYPE_NAMES.get(d.type, str(d.type))})"]
    if d.description:
        parts[0] += ":"
        parts.append(" ".join(d.description.split()))
    for r in list(d.floating_point_range) + list(d.integer_range):
        step = f" step {format_value(r.step)}" if r.step else ""
        parts.append(f"[{format_value(r.from_value)} .. {format_value(r.to_value)}{step}]")
    if d.additional_constraints:
        parts.append(f"({d.additional_constraints})")
    if d.read_only:
        parts.append("(read-only)")
    return " ".join(parts)


def _set(session: Session, name: str, value: Any) -> int:
    code, line = set_value(session, name, value)
    print(line, file=sys.stdout if code == 0 else sys.stderr)
    return code


def set_value(session: Session, name: str, value: Any) -> tuple[int, str]:
    """Set ``name`` to ``value`` (a parsed VALUE) as ``servo-sim param set`` does: the exit
    code (0 set, 1 rejected) and its line; a :class:`ParamToolError` for a user error."""
    param, value = coerced_parameter(name, value, session.get_msg(name).type)
    result = session.set(param)
    shown = format_value(value)
    if result.successful:
        return 0, f"set {session.node_name} {name} = {shown}"
    return REJECTED, f"{session.node_name} rejected {name} = {shown}: {result.reason}"


def coerced_parameter(name: str, value: Any, current_type: int) -> tuple[Any, Any]:
    """The rclpy Parameter ``servo-sim param set`` sends for ``value`` to a parameter whose
    current type is ``current_type``, and the value it holds: an int (int list) for a double
    (double array) becomes a float (float list), an empty list keeps the parameter's array
    type. :class:`ParamToolError` when ``value`` cannot be a parameter value."""
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter

    if current_type == ParameterType.PARAMETER_DOUBLE and _kind(value) == "int":
        value = float(value)
    elif (
        current_type == ParameterType.PARAMETER_DOUBLE_ARRAY
        and isinstance(value, list)
        and all(_kind(v) in ("int", "float") for v in value)
    ):
        value = [float(v) for v in value]
    kind = None
    if isinstance(value, list) and not value and current_type >= ParameterType.PARAMETER_BYTE_ARRAY:
        kind = Parameter.Type(current_type)  # an empty list has no item type: keep the parameter's
    try:
        return Parameter(name, kind, value), value
    except (TypeError, ValueError) as err:
        raise ParamToolError(f"value {value!r} cannot be a parameter value ({err})") from err
