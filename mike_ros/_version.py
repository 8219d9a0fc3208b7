"""The one version number lives in package.xml; this reads it wherever the package is installed."""

import os
import re


def _read_version():
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [
        os.path.join(here, "package.xml"),  # copied beside the module at install time
        os.path.join(os.path.dirname(here), "package.xml"),  # source tree
    ]
    for path in candidates:
        try:
            with open(path, encoding="utf-8") as f:
                m = re.search(r"<version>\s*([^<\s]+)\s*</version>", f.read())
        except OSError:
            continue
        if m:
            return m.group(1)
    try:  # a plain `pip install .` carries the version in its metadata
        from importlib.metadata import version

        return version("mike_ros")
    except Exception:
        return "0+unknown"


__version__ = _read_version()
