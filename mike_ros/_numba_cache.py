"""Where numba keeps the compiled models: a directory keyed by the source of every model module.

numba's own cache (``cache=True``) checks only the file of the function it compiles, so an edit of
``pneumatics.py`` would leave ``mike_core``'s compiled integrator, which inlines it, silently stale.
Keying the cache directory by a hash of all of ``mike_ros/models/*.py`` makes any model edit recompile.
Must run before numba is imported; a user's own NUMBA_CACHE_DIR wins."""

import glob
import hashlib
import os
import shutil
import sys

_PREFIX = "numba-"


def models_hash(models_dir):
    h = hashlib.sha1()
    for path in sorted(glob.glob(os.path.join(models_dir, "*.py"))):
        h.update(os.path.basename(path).encode())
        with open(path, "rb") as f:
            h.update(f.read())
    return h.hexdigest()[:16]


def cache_dir(models_dir):
    """The keyed cache directory (created; older keyed siblings are removed), or None if none is writable."""
    key = _PREFIX + models_hash(models_dir)
    for base in (os.path.join(models_dir, "__pycache__"),
                 os.path.join(os.path.expanduser("~"), ".cache", "mike_ros")):
        try:
            os.makedirs(os.path.join(base, key), exist_ok=True)
        except OSError:
            continue
        if not os.access(os.path.join(base, key), os.W_OK):
            continue
        for old in glob.glob(os.path.join(base, _PREFIX + "*")):
            if os.path.basename(old) != key:
                shutil.rmtree(old, ignore_errors=True)
        return os.path.join(base, key)
    return None


def configure():
    if "NUMBA_CACHE_DIR" in os.environ or "numba" in sys.modules:
        return
    d = cache_dir(os.path.join(os.path.dirname(os.path.abspath(__file__)), "models"))
    if d is not None:
        os.environ["NUMBA_CACHE_DIR"] = d
