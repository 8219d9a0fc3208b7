"""Repair the ros-jazzy wheels' exported CMake files inside a venv (see ../shared/ROS_NOTES.md).

The wheels were built in a manylinux container; their exported targets name that machine's Python
include and numpy include directories, and CMake then refuses the imported targets. Replace those
paths with this interpreter's. Touches only files under the given prefix.
"""

import glob
import os
import sys
import sysconfig

import numpy


def main(prefix):
    py_inc = sysconfig.get_paths()["include"]
    np_inc = numpy.get_include()
    changed = 0
    for path in glob.glob(os.path.join(prefix, "share", "*", "cmake", "*.cmake")):
        with open(path, encoding="utf-8") as f:
            text = f.read()
        new = text
        for old in ("/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include",
                    "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/core/include"):
            new = new.replace(old, np_inc)
        for minor in ("310", "311", "312", "313"):
            new = new.replace(f"/opt/python/cp{minor}-cp{minor}/include/python3.{minor[1:]}", py_inc)
        if new != text:
            with open(path, "w", encoding="utf-8") as f:
                f.write(new)
            changed += 1
    print(f"make setup: repaired build-machine include paths in {changed} CMake files of the wheels")


if __name__ == "__main__":
    main(sys.argv[1])
