"""An example task package for pi2: registers the task "throw" through the pi2.tasks entry points."""

from setuptools import setup

setup(
    name="pi2-throw",
    version="0.1.0",
    description="pi2 example task: a planar arm throws a ball to a target",
    packages=["pi2_throw"],
    package_data={"pi2_throw": ["recommended.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/pi2_throw"]),
        ("share/pi2_throw", ["package.xml"]),
    ],
    install_requires=["numpy"],  # and pi2 (pi2_ros), installed beside it
    entry_points={"pi2.tasks": ["throw = pi2_throw.registration:THROW"]},
)
