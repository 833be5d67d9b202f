"""Commands built on the layers above: reproduce, param, replay, bench, the Foxglove bridge."""
