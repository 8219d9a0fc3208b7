"""package.xml declares what the code uses, and only that (issue 12 item 4), with keys rosdep resolves
(item 3).

The code's imports are read from its syntax trees (mike_ros/, launch/, the executable templates in
scripts/), including imports inside functions. An import is a ROS package when the ament index of the
.venv prefix (the ros-jazzy wheels) lists it, or rosdistro's jazzy/distribution.yaml does (the vendored
excerpt test/data/rosdistro_jazzy_keys.yaml, for launch and launch_ros which have no wheels here). Other
non-stdlib imports must map to a rosdep key through PYTHON_KEYS."""

import ast
import glob
import os
import sys
import xml.etree.ElementTree as ET

import yaml

from conftest import REPO, VENV_BIN

VENV = os.path.dirname(VENV_BIN)
DATA = os.path.join(REPO, "test", "data", "rosdistro_jazzy_keys.yaml")
# import name -> the rosdep key that installs it
PYTHON_KEYS = {
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib", "numba": "python3-numba",
    # rosdep has no key for mcap itself; the pip key mcap-ros2-support requires mcap>=1.6.0, and mcap
    # requires zstandard and lz4
    "mcap": "mcap-ros2-support", "zstandard": "mcap-ros2-support", "lz4": "mcap-ros2-support",
    "tqdm": "python3-tqdm", "PIL": "python3-pil",
}
# no rosdep key exists for these (rosdistro rosdep/python.yaml): the README's real-Jazzy section installs
# them with pip; this test checks it names each
PIP_ONLY = {"SALib": "SALib", "distributed": "distributed", "pyarrow": "pyarrow", "imageio_ffmpeg": "imageio-ffmpeg"}
# imported only as a fallback (the bag analysis decodes with rosbags when rclpy's types are missing,
# i.e. after `pip install .` without ROS): a test dependency is enough
OPTIONAL = {"rosbags": "python3-rosbags-pip"}
# declared without an import: the rosidl runtime that the generated mike_ros.msg/srv modules load
IMPLIED = {"rosidl_default_runtime"}
TEST_KEYS = {"python3-pytest", "python3-rosbags-pip"}


def code_files():
    files = glob.glob(os.path.join(REPO, "mike_ros", "**", "*.py"), recursive=True)
    files += glob.glob(os.path.join(REPO, "launch", "*.py")) + glob.glob(os.path.join(REPO, "scripts", "*.in"))
    return sorted(files)


def imported_top_level():
    """{top-level module: first file importing it} of every absolute import."""
    out = {}
    for path in code_files():
        tree = ast.parse(open(path, encoding="utf-8").read(), path)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for n in names:
                out.setdefault(n.split(".")[0], os.path.relpath(path, REPO))
    return out


def interface_packages():
    """Packages whose types msg/ and srv/ use (``pkg/Type`` fields)."""
    pkgs = set()
    for path in glob.glob(os.path.join(REPO, "msg", "*.msg")) + glob.glob(os.path.join(REPO, "srv", "*.srv")):
        for line in open(path, encoding="utf-8"):
            line = line.split("#")[0].strip()
            if line and "/" in line.split()[0]:
                pkgs.add(line.split()[0].split("/")[0])
    return pkgs


def declared():
    root = ET.parse(os.path.join(REPO, "package.xml")).getroot()
    deps = {}
    for tag in ("buildtool_depend", "build_depend", "depend", "exec_depend", "build_export_depend",
                "test_depend"):
        for e in root.findall(tag):
            deps.setdefault(e.text.strip(), set()).add(tag)
    return deps


def jazzy_readme_section():
    readme = open(os.path.join(REPO, "README.md"), encoding="utf-8").read()
    return readme.split("## With a real ROS 2 Jazzy install", 1)[1].split("\n## ", 1)[0]


def rosdistro():
    with open(DATA, encoding="utf-8") as f:
        return yaml.safe_load(f)


def ros_packages():
    index = os.path.join(VENV, "share", "ament_index", "resource_index", "packages")
    assert os.path.isdir(index), "no ament index in .venv: run 'make setup'"
    return set(os.listdir(index)) | set(rosdistro()["jazzy_packages"])


RUN = {"depend", "exec_depend"}


def test_every_imported_ros_package_is_declared():
    ros = ros_packages()
    deps = declared()
    imports = imported_top_level()
    missing = {m: f for m, f in imports.items() if m in ros and m != "mike_ros" and not deps.get(m, set()) & RUN}
    assert not missing, f"ROS packages imported but not declared as depend/exec_depend: {missing}"
    missing = sorted(p for p in interface_packages() if "depend" not in deps.get(p, set()))
    assert not missing, f"msg/srv use packages not declared as <depend>: {missing}"


def test_every_third_party_import_has_a_declared_rosdep_key():
    ros = ros_packages()
    deps = declared()
    problems = []
    for m, f in sorted(imported_top_level().items()):
        if m in ros or m == "mike_ros" or m in sys.stdlib_module_names:
            continue
        if m in PIP_ONLY:
            if PIP_ONLY[m] not in jazzy_readme_section():
                problems.append(f"{m} ({f}): no rosdep key; the README's Jazzy section must pip-install {PIP_ONLY[m]}")
            continue
        if m in OPTIONAL:
            if OPTIONAL[m] not in deps:
                problems.append(f"{m} ({f}): declare {OPTIONAL[m]}")
            continue
        key = PYTHON_KEYS.get(m)
        if key is None:
            problems.append(f"{m} ({f}): no rosdep key known; add it to package.xml and PYTHON_KEYS")
        elif not deps.get(key, set()) & RUN:
            problems.append(f"{m} ({f}): declare <exec_depend>{key}</exec_depend>")
    assert not problems, problems


def test_nothing_declared_is_unused():
    imports = set(imported_top_level())
    used = imports | interface_packages() | IMPLIED | TEST_KEYS
    used |= {PYTHON_KEYS[m] for m in imports if m in PYTHON_KEYS}
    unused = sorted(k for k, tags in declared().items() if tags != {"buildtool_depend"} and k not in used)
    assert not unused, f"declared in package.xml but nothing uses them: {unused}"


def test_every_key_resolves_in_rosdistro():
    """The keys exist in rosdistro (vendored excerpt): ROS packages in jazzy/distribution.yaml, the rest
    in rosdep/python.yaml with an Ubuntu resolution."""
    data = rosdistro()
    ros = set(data["jazzy_packages"])
    keys = data["rosdep_keys"]
    for k in declared():
        assert k in ros or k in keys, f"{k} is neither a Jazzy package nor a rosdep key in {DATA}"
        if k in keys:
            assert keys[k], k
    # the README's real-Jazzy instructions match: numba from rosdep (apt), no plain `pip install`
    section = jazzy_readme_section()
    assert "rosdep install --from-paths src --ignore-src" in section
    assert "pip install numba" not in section and "--break-system-packages" not in section
    assert "PIP_BREAK_SYSTEM_PACKAGES=1" in section  # rosdep's documented way for its pip keys (PEP 668)
