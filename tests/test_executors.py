"""Every node leaves its executor through ``spinning``: removed and shut down before destruction."""

from __future__ import annotations

import pytest
import rclpy

from motor_sim.ros.executors import KINDS, spinning


@pytest.mark.parametrize("kind", KINDS)
def test_spinning_releases_the_node_also_on_error(rclpy_context, kind) -> None:
    node = rclpy.create_node("held", context=rclpy_context)
    with pytest.raises(RuntimeError, match="inside"), spinning(node, kind) as executor:
        assert node in executor.get_nodes()
        executor.spin_once(timeout_sec=0.01)
        raise RuntimeError("inside")
    assert node not in executor.get_nodes()
    node.destroy_node()  # returns: nothing holds the node's handles any more
