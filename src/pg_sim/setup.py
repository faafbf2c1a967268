from setuptools import find_packages, setup

PACKAGE = "pg_sim"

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
    maintainer="passive-gripper maintainers",
    maintainer_email="maintainers@passive-gripper.dev",
    description="Simulation: a simulated UR5 behind the UR driver's interfaces (model and node).",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={"console_scripts": ["sim_ur5_node = pg_sim.sim_ur5_node:main"]},
)
