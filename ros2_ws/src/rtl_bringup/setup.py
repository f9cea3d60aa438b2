"""rtl_bringup: Bring-up: the rtl command line, the demo, (later) launcher and recorder."""
from setuptools import find_packages, setup

PACKAGE = "rtl_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="Bring-up: the rtl command line, the demo, (later) launcher and recorder.",
    license="Apache-2.0",
    python_requires=">=3.11",
    packages=find_packages(exclude=["test*"]),
    package_data={PACKAGE: ["config/*.yaml", "config/*/*.yaml", "*.xml", "models/*.pt"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    zip_safe=False,
    entry_points={"console_scripts": ["rtl = rtl_bringup.cli:main",
                                      "rtl_recorder = rtl_bringup.recorder_node:main"]},
)
