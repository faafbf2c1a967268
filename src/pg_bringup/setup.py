from glob import glob

from setuptools import find_packages, setup

PACKAGE = "pg_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # The report's page template, stylesheet, scripts and vendored three.js (with its licence) are read
    # from the installed package.
    package_data={"pg_bringup.report": ["*.html", "*.css", "*.js", "vendor/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.rviz") + glob("config/*.json")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="passive-gripper maintainers",
    maintainer_email="maintainers@passive-gripper.dev",
    description=(
        "CLI, process supervisor, orchestrator, MCAP recorder, launch files and the one params file of passive-gripper."
    ),
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "recorder_node = pg_bringup.recorder_node:main",
            "orchestrator_node = pg_bringup.orchestrator_node:main",
        ]
    },
)
