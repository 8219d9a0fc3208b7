"""Locate and load the YAML files in ``config/`` wherever the package is installed.

Search order: ``$MIKE_ROS_CONFIG_DIR``; the ament share directory (``<prefix>/share/mike_ros/config``,
found through ``AMENT_PREFIX_PATH`` or next to the running interpreter's prefix); the source tree.
"""

import os
import sys

from mike_ros.errors import UserError


def config_dirs():
    dirs = []
    env = os.environ.get("MIKE_ROS_CONFIG_DIR")
    if env:
        dirs.append(env)
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    for prefix in prefixes:
        dirs.append(os.path.join(prefix, "share", "mike_ros", "config"))
    here = os.path.dirname(os.path.abspath(__file__))
    dirs.append(os.path.join(os.path.dirname(here), "config"))
    return dirs


def find_config(name):
    """Return the path of config file ``name`` (e.g. ``"mike.yaml"``); a path is returned as is."""
    if not isinstance(name, str) or not name:
        raise UserError(f"config file name {name!r} is empty or not text; give a YAML file name or path")
    if os.path.sep in name or os.path.exists(name):
        if not os.path.exists(name):
            raise UserError(f"config file '{name}' does not exist; give an existing YAML file")
        return name
    for d in config_dirs():
        path = os.path.join(d, name)
        if os.path.exists(path):
            return path
    raise UserError(f"config file '{name}' not found in {config_dirs()}; reinstall with 'make setup'")


def load_yaml(name, _depth=0):
    """Load a YAML config file by name or path; a syntax error becomes a one-line UserError.

    A file with a top-level ``extends: <base file>`` is an overlay: its keys replace the base's (nested
    sections merge key by key; a number given for an estimate written ``{value, range}`` replaces its
    value and keeps its range). A key the base does not have is refused (a typo must not pass silently).
    The base is looked up next to the overlay first, then like any config name."""
    path, data = _load_one(name)
    base_name = data.pop("extends", None)
    if base_name is None:
        return data
    if not isinstance(base_name, str) or not base_name:
        raise UserError(f"config file '{path}': 'extends' must name a YAML file, got {base_name!r}")
    if _depth >= 8:
        raise UserError(f"config file '{path}': 'extends' chain deeper than 8 files (a cycle?)")
    sibling = os.path.join(os.path.dirname(os.path.abspath(path)), base_name)
    base = load_yaml(sibling if os.path.exists(sibling) else base_name, _depth + 1)
    _overlay(base, data, path, "")
    return base


def _overlay(base, over, path, prefix):
    for k, v in over.items():
        key = prefix + str(k)
        if k not in base:
            raise UserError(f"config file '{path}': key '{key}' is not in the file it extends; check the name")
        b = base[k]
        if isinstance(b, dict) and "value" in b and not isinstance(v, dict):
            b["value"] = v  # an estimate {value, range}: the overlay sets the value, the range stays
        elif isinstance(b, dict) and isinstance(v, dict) and "value" not in b:
            _overlay(b, v, path, key + ".")
        else:
            base[k] = v


def _load_one(name):
    """(path, mapping) of one YAML file, errors as one-line UserErrors."""
    import yaml

    from mike_ros.fsutil import require_regular_file

    path = require_regular_file(find_config(name), "config file")
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise UserError(f"config file '{path}' is not valid YAML{where}; fix the file") from None
    except UnicodeDecodeError as exc:
        raise UserError(f"config file '{path}' is not UTF-8 text (byte {exc.start}); give a YAML file") from None
    except OSError as exc:
        raise UserError(f"cannot read config file '{path}': {exc.strerror}") from None
    if data is None:
        return path, {}
    if not isinstance(data, dict):
        raise UserError(f"config file '{path}' holds a {type(data).__name__}, not a mapping of keys; "
                        f"give a YAML file of 'key: value' lines")
    return path, data
