"""A node's parameter services called from a private rclpy Context (set, set atomically, get)."""

from __future__ import annotations

import pytest
import rclpy
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

#: ParameterValue field of each scalar type a test reads back.
_FIELDS = {
    ParameterType.PARAMETER_DOUBLE: "double_value",
    ParameterType.PARAMETER_STRING: "string_value",
    ParameterType.PARAMETER_INTEGER: "integer_value",
    ParameterType.PARAMETER_BOOL: "bool_value",
}


class ParameterClient:
    """set/get/set-atomically on one node's parameter services, from a private Context."""

    def __init__(self, context, node_name: str, wait: float = 20.0) -> None:
        self.name = node_name
        self.node = rclpy.create_node("parameter_test_client", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.clients = {
            "set": self.node.create_client(SetParameters, f"/{node_name}/set_parameters"),
            "get": self.node.create_client(GetParameters, f"/{node_name}/get_parameters"),
            "atomic": self.node.create_client(
                SetParametersAtomically, f"/{node_name}/set_parameters_atomically"
            ),
        }
        for name, client in self.clients.items():
            if not client.wait_for_service(timeout_sec=wait):
                pytest.fail(f"{node_name}: {name} parameter service not available within {wait} s")

    def _call(self, which: str, request):
        # A response sent before the server matched this client's response reader is lost
        # (volatile), which happens when discovery is slow on a loaded machine: ask again.
        # Every request here is idempotent.
        for _ in range(3):
            future = self.clients[which].call_async(request)
            self.executor.spin_until_future_complete(future, timeout_sec=10.0)
            if future.done():
                return future.result()
            self.clients[which].remove_pending_request(future)
        pytest.fail(f"{self.name}: no answer to {which} in 3 tries of 10 s")

    def set(self, name: str, value) -> tuple[bool, str]:
        """Set one parameter; (successful, reason)."""
        msg = Parameter(name, value=value).to_parameter_msg()
        (result,) = self._call("set", SetParameters.Request(parameters=[msg])).results
        return result.successful, result.reason

    def set_atomically(self, **values) -> tuple[bool, str]:
        msgs = [Parameter(n, value=v).to_parameter_msg() for n, v in values.items()]
        result = self._call("atomic", SetParametersAtomically.Request(parameters=msgs)).result
        return result.successful, result.reason

    def get(self, name: str):
        (value,) = self._call("get", GetParameters.Request(names=[name])).values
        if value.type not in _FIELDS:
            raise AssertionError(f"{name}: unexpected parameter type {value.type}")
        return getattr(value, _FIELDS[value.type])

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
