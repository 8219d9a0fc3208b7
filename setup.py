"""Packaging metadata of the Python code (ROS-free part: models, analysis, bag reading, their CLI).

With ROS (colcon) or `make setup`, CMakeLists.txt installs this package together with the generated
mike_ros.msg / mike_ros.srv; `pip install .` on any machine gives the commands that need no ROS graph
(fixed-point, basin, bifurcation, walk, figures, analyze). The version is read from package.xml.
"""

import glob
import re

from setuptools import find_packages, setup

with open("package.xml", encoding="utf-8") as f:
    VERSION = re.search(r"<version>\s*([^<\s]+)\s*</version>", f.read()).group(1)

setup(
    name="mike_ros",
    version=VERSION,
    description="Emulation of the biped Mike (Wisse et al. 2005): models, Poincare analysis, MCAP bags",
    license="Apache-2.0",
    python_requires=">=3.10",
    packages=find_packages(include=["mike_ros", "mike_ros.*"]),
    data_files=[("share/mike_ros/config", sorted(glob.glob("config/*.yaml")))],
    install_requires=["numpy", "scipy", "numba", "matplotlib", "pyyaml", "mcap", "zstandard"],
    entry_points={"console_scripts": ["mike-ros = mike_ros.cli:main"]},
)
