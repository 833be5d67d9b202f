"""ament_python package: the plant (bond graph core, integrator) and its ROS 2 nodes."""

from setuptools import find_packages, setup

PACKAGE = "motor_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="servo-sim developers",
    maintainer_email="servo-sim@example.org",
    description="Simulated geared DC motor: bond graph core, exact integration, plant node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "motor_sim_node = motor_sim.ros.plant_node:main",
            "voltage_source = motor_sim.ros.voltage_source_node:main",
        ],
    },
)
