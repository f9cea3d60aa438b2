"""rtl_sensing: State estimation (Kalman filter over IMU and leg kinematics) and point clouds in the world frame."""
from setuptools import find_packages, setup

PACKAGE = "rtl_sensing"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="State estimation (Kalman filter over IMU and leg kinematics) and point clouds in the world frame.",
    license="Apache-2.0",
    python_requires=">=3.11",
    packages=find_packages(exclude=["test*"]),
    package_data={PACKAGE: ["config/*.yaml", "config/*/*.yaml", "*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    zip_safe=False,
    entry_points={"console_scripts": ["sensing = rtl_sensing.sensing_node:main"]},
)
