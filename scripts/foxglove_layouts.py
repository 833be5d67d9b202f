"""Write ``config/foxglove/servo_sim.json``: the paper's views as one Foxglove layout (tabs).

Built with ``foxglove.layouts`` (the SDK's layout model) so the file is what Foxglove and
Lichtblick import; run again after changing a topic or a signal's position in its message.
"""

from __future__ import annotations

from pathlib import Path

import foxglove.layouts as fl

from controllers.registry import default_signals

OUT = Path(__file__).resolve().parents[1] / "config" / "foxglove" / "servo_sim.json"


def signal(node: str, kind: str, name: str) -> str:
    """Message path of one law signal in ``/<node>/signals`` (a named array)."""
    return f"/{node}/signals.position[{list(default_signals(kind).values()).index(name)}]"


def plot(title: str, series: list[tuple[str, str]]) -> fl.PlotPanel:
    paths = [
        fl.PlotSeries(value=path, label=label, timestamp_method="headerStamp")
        for label, path in series
    ]
    return fl.PlotPanel(title=title, config=fl.PlotConfig(paths=paths, legend_display="top"))


def column(*panels: fl.PlotPanel) -> fl.SplitContainer:
    return fl.SplitContainer(
        direction="column", items=[fl.SplitItem(content=p, proportion=1) for p in panels]
    )


THETA = ("theta [rad]", "/joint_states.position[0]")
OMEGA = ("omega [rad/s]", "/joint_states.velocity[0]")
THETA_REF = ("theta_d [rad]", "/reference.points[0].positions[0]")
OMEGA_REF = ("omega_d [rad/s]", "/reference.points[0].velocities[0]")
VOLTAGE = ("u applied [V]", "/motor/voltage.vector.x")
COMMAND = ("u command [V]", "/motor/voltage_command.vector.x")

TABS = {
    "Fig 10 PID speed": column(
        plot("angle", [THETA]),
        plot("speed and reference (tach: 1 V s/rad)", [OMEGA, OMEGA_REF]),
        plot(
            "PID terms",
            [
                (n, signal("pid_controller", "pid", n))
                for n in ("error", "p_term", "i_term", "d_term")
            ],
        ),
    ),
    "Fig 14 ARSMC tracking": column(
        plot("angle and reference", [THETA, THETA_REF]),
        plot("speed and reference", [OMEGA, OMEGA_REF]),
        plot(
            "error and sliding surface",
            [(n, signal("arsmc_controller", "arsmc", n)) for n in ("error", "sliding_surface")],
        ),
    ),
    "Figs 17/18 ARSMC motor": column(
        plot("angle and reference", [THETA, THETA_REF]),
        plot(
            "control u and its parts",
            [VOLTAGE]
            + [(n, signal("arsmc_controller", "arsmc", n)) for n in ("u_a", "u_s1", "u_s2")],
        ),
        plot(
            "inertia estimate J_hat",
            [("J_hat", signal("arsmc_controller", "arsmc", "inertia_estimate"))],
        ),
    ),
    "State": column(
        plot("angle", [THETA]),
        plot("speed", [OMEGA]),
        plot(
            "current and tachogenerator",
            [
                ("current [A]", "/motor/current.vector.x"),
                ("tach [V]", "/motor/tach_voltage.vector.x"),
            ],
        ),
    ),
    "Command": column(plot("voltage: command and applied", [COMMAND, VOLTAGE])),
}


def main() -> None:
    layout = fl.Layout(
        content=fl.TabContainer(
            tabs=[fl.TabItem(title=title, content=content) for title, content in TABS.items()]
        )
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(layout.to_json() + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
