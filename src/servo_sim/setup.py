"""ament_python package: the servo-sim CLI, run orchestration, rosbag2 recorder and export."""

from setuptools import find_packages, setup

PACKAGE = "servo_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={"servo_sim.lab": ["static/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="servo-sim developers",
    maintainer_email="servo-sim@example.org",
    description="servo-sim CLI: orchestration, rosbag2 recording with rosbags, export.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "servo-sim = servo_sim.cli:main",
            "recorder = servo_sim.recording.recorder_node:main",
        ],
    },
)
