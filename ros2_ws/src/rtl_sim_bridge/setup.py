"""rtl_sim_bridge: MuJoCo Go2 in a wild world, bridged to ROS 2 topics (clock, IMU, joints, contacts, depth points)."""
from setuptools import find_packages, setup

PACKAGE = "rtl_sim_bridge"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="MuJoCo Go2 in a wild world, bridged to ROS 2 topics (clock, IMU, joints, contacts, depth points).",
    license="Apache-2.0",
    python_requires=">=3.11",
    packages=find_packages(exclude=["test*"]),
    package_data={PACKAGE: ["config/*.yaml", "config/*/*.yaml", "*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    zip_safe=False,
    entry_points={"console_scripts": ["sim_bridge = rtl_sim_bridge.bridge_node:main"]},
)
