"""rtl_locomotion: Gait, swing legs, stance-force QP, HA-Teacher, HP-Student and the coordinator."""
from setuptools import find_packages, setup

PACKAGE = "rtl_locomotion"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="Gait, swing legs, stance-force QP, HA-Teacher, HP-Student and the coordinator.",
    license="Apache-2.0",
    python_requires=">=3.11",
    packages=find_packages(exclude=["test*"]),
    package_data={PACKAGE: ["config/*.yaml", "config/*/*.yaml", "*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    zip_safe=False,
    entry_points={"console_scripts": ["joint_hold = rtl_locomotion.joint_hold_node:main",
                                          "leg_controller = rtl_locomotion.leg_controller_node:main",
                                          "teacher = rtl_locomotion.teacher_node:main",
                                          "coordinator = rtl_locomotion.coordinator_node:main",
                                          "scripted_student = rtl_locomotion.scripted_student_node:main",
                                          "student = rtl_locomotion.student_node:main"]},
)
