"""Full ``ros2msg`` message definitions, exactly as rosbag2 (Jazzy) stores them in MCAP schemas.

rosbag2's local message-definition source reads ``<share>/<pkg>/msg/<Type>.msg`` and appends, depth
first, every dependency not seen before: ``"\\n"``, a line of 80 ``=``, ``"MSG: <name>\\n"`` and that
dependency's text. Dependencies of one file are visited in sorted (byte) order of their names; a name
is the type as written in the field (``std_msgs/Header``) or, when written without a package,
``<package of the file>/<Type>``. The first word of every non-comment line is taken as a field or
constant type; primitive types are skipped. File texts are used byte for byte (trailing newlines
included), so ``Type.msg`` ending in ``\\n`` gives ``...\\n\\n====...``.

Deviations, only where rosbag2 itself would fail to find a definition: the bare ``Header`` means
``std_msgs/Header`` (as rosidl reads it), and ``wstring`` counts as primitive.
"""

import json
import os
import re
import sys

from mike_ros.errors import UserError

SEPARATOR = "=" * 80

PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})

# First word of each line that is not a comment: the field/constant type, optionally an array.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_2 = re.compile(rf"^({_NAME})/({_NAME})$")
_TYPE_3 = re.compile(rf"^({_NAME})/({_NAME})/({_NAME})$")


def split_type_name(type_name):
    """``'pkg/msg/Type'`` or ``'pkg/Type'`` -> ``(pkg, 'msg', Type)``; UserError if malformed."""
    m = _TYPE_3.match(type_name or "")
    if m:
        return m.group(1), m.group(2), m.group(3)
    m = _TYPE_2.match(type_name or "")
    if m:
        return m.group(1), "msg", m.group(2)
    raise UserError(f"malformed message type {type_name!r}: expected 'package/msg/Type'")


def normalize_type_name(type_name):
    """``'pkg/Type'`` -> ``'pkg/msg/Type'`` (rosbag2 and MCAP schemas use the long form)."""
    pkg, ns, name = split_type_name(type_name)
    return f"{pkg}/{ns}/{name}"


def default_prefixes():
    """Install prefixes searched for ``share/<pkg>/msg``: ``AMENT_PREFIX_PATH``, then ``sys.prefix``."""
    out = []
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) + [sys.prefix]:
        if p and p not in out:
            out.append(p)
    return out


def parse_dependencies(text, package):
    """Sorted dependency names of one ``.msg`` text, as rosbag2 finds them."""
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in PRIMITIVE_TYPES:
            continue
        if "/" not in t:
            t = "std_msgs/Header" if t == "Header" else f"{package}/{t}"
        deps.add(t)
    return sorted(deps)


class DefinitionLibrary:
    """Finds ``.msg`` files and builds full definitions; caches file texts.

    ``prefixes``: install prefixes (``<prefix>/share/<pkg>/msg/<Type>.msg``); default
    :func:`default_prefixes`. ``extra_dirs``: ``{package: directory holding <Type>.msg}`` searched
    first (e.g. a source tree's ``msg/`` before it is built).
    """

    def __init__(self, prefixes=None, extra_dirs=None):
        self.prefixes = list(prefixes) if prefixes is not None else default_prefixes()
        self.extra_dirs = dict(extra_dirs or {})
        self._texts = {}

    def find_file(self, type_name, ext=".msg"):
        pkg, ns, name = split_type_name(type_name)
        candidates = []
        if pkg in self.extra_dirs and ns == "msg":
            candidates.append(os.path.join(self.extra_dirs[pkg], name + ext))
        for prefix in self.prefixes:
            candidates.append(os.path.join(prefix, "share", pkg, ns, name + ext))
        for c in candidates:
            if os.path.isfile(c):
                return c
        return None

    def text(self, type_name):
        """Bytes-exact text (str) of one ``.msg`` file; UserError if not found."""
        key = normalize_type_name(type_name)
        if key not in self._texts:
            path = self.find_file(type_name)
            if path is None:
                where = ", ".join(self.prefixes) or "(no prefixes)"
                raise UserError(
                    f"unknown message type {type_name!r}: no {key.split('/')[-1]}.msg under "
                    f"share/{key.split('/')[0]}/msg in {where}; install its package or source "
                    f"its setup file (AMENT_PREFIX_PATH)")
            try:
                with open(path, "rb") as f:
                    self._texts[key] = f.read().decode("utf-8")
            except (OSError, UnicodeDecodeError) as e:
                raise UserError(f"cannot read message definition {path}: {e}") from None
        return self._texts[key]

    def full_text(self, type_name, max_depth=50):
        """Complete ``ros2msg`` definition of ``type_name`` with all dependencies (rosbag2 layout)."""
        seen = set()

        def append(name, package, depth):
            if depth <= 0:
                raise UserError(f"message definition of {type_name!r} nests too deep (cycle?)")
            text = self.text(name)
            parts = [text]
            for dep in parse_dependencies(text, package):
                if dep not in seen:
                    seen.add(dep)
                    parts.append(f"\n{SEPARATOR}\nMSG: {dep}\n")
                    parts.append(append(dep, split_type_name(dep)[0], depth - 1))
            return "".join(parts)

        pkg = split_type_name(type_name)[0]
        return append(type_name, pkg, max_depth)

    def type_hash(self, type_name):
        """RIHS01 type hash from ``<Type>.json`` next to the .msg (as rosidl installs it), or ``''``."""
        path = self.find_file(type_name, ".json")
        if path is None:
            return ""
        want = normalize_type_name(type_name)
        try:
            with open(path, encoding="utf-8") as f:
                for entry in json.load(f).get("type_hashes", []):
                    if entry.get("type_name") == want:
                        return str(entry.get("hash_string", ""))
        except (OSError, ValueError, AttributeError):
            pass
        return ""


_default_library = None


def _library():
    global _default_library
    if _default_library is None:
        _default_library = DefinitionLibrary()
    return _default_library


def message_definition(type_name, library=None):
    """Full ``ros2msg`` schema text of ``type_name`` (``pkg/msg/Type``) as rosbag2 writes it."""
    return (library or _library()).full_text(type_name)
