from setuptools import find_packages, setup

PACKAGE = "pg_pick"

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
    description=(
        "The pick on the arm: timing (ruckig), the vertical lift, the UR driver's interfaces, the joint "
        "trajectory controller's model, tracking errors, and the driver node (ExecutePick)."
    ),
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={"console_scripts": ["driver_node = pg_pick.driver_node:main"]},
)
