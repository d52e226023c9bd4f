"""ament_python package ncs_testbed: the delayed DC-motor loop over ROS 2, and its theory."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ncs_testbed"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="ROS 2 testbed for networked control with time delay, with exact delay margins",
    license="Apache-2.0",
    python_requires=">=3.11",
    packages=find_packages(
        include=[
            PACKAGE,
            f"{PACKAGE}.*",
            "dc_motor_sim*",
            "pi_controller*",
            "delay_relay*",
            "ncs_lockstep*",
            "ncs_nodekit*",
            "shear_frame_sim*",
            "structure_controller*",
        ]
    ),
    # Read by the code itself at run time (the Fast DDS profile of a local run), so it travels
    # with the module, found next to it from the source tree and from any install.
    package_data={f"{PACKAGE}.ros": ["*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/grids", glob("config/grids/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        # The nodes, in the layout `ros2 run ncs_testbed <exe>` searches, and only there: pip
        # ignores setup.cfg's install_scripts, so console scripts could not land here.
        (f"lib/{PACKAGE}", glob("bin/*")),
    ],
    install_requires=[
        "ros-jazzy-rclpy[fastrtps]==7.1.6",
        "ros-jazzy-common-interfaces==5.3.6",
        "numpy>=2.0,<3",
        "scipy>=1.13,<2",
        "mcap>=1.2,<2",
        "mcap-ros2-support>=0.5,<1",
        "matplotlib>=3.8,<4",
        "PyYAML>=6,<7",
    ],
    extras_require={"test": ["pytest>=8", "hypothesis>=6.100", "ruff>=0.6"]},
    zip_safe=True,
    # The command line is a console script on PATH (<prefix>/bin), not a node: `ros2 run`
    # is for the nodes above, and a second copy under lib/ would be one executable twice.
    entry_points={"console_scripts": ["ncs-testbed = ncs_testbed.cli:main"]},
)
