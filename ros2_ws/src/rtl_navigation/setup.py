"""rtl_navigation: BEV height map, occupancy, Fast-Marching cost map and the candidate-spline planner."""
from setuptools import find_packages, setup

PACKAGE = "rtl_navigation"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="BEV height map, occupancy, Fast-Marching cost map and the candidate-spline planner.",
    license="Apache-2.0",
    python_requires=">=3.11",
    packages=find_packages(exclude=["test*"]),
    package_data={PACKAGE: ["config/*.yaml", "config/*/*.yaml", "*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    zip_safe=False,
    entry_points={"console_scripts": ["navigation = rtl_navigation.navigation_node:main"]},
)
