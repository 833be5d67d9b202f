"""ament_python package: PID, SMC and ARSMC laws (pure Python) and the nodes hosting them."""

from setuptools import find_packages, setup

PACKAGE = "controllers"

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
    description="PID, SMC and ARSMC control laws and the ROS 2 nodes that host them.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "pid_controller = controllers.ros.controller_node:pid_main",
            "smc_controller = controllers.ros.controller_node:smc_main",
            "arsmc_controller = controllers.ros.controller_node:arsmc_main",
            "lti_controller = controllers.ros.controller_node:lti_main",
            "bond_graph_controller = controllers.ros.controller_node:bond_graph_main",
            "custom_controller = controllers.ros.controller_node:custom_main",
            "reference_generator = controllers.ros.reference_node:main",
        ],
    },
)
