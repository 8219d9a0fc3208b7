"""The compiled models' cache is keyed by the source of every model module (mike_ros/_numba_cache.py):
an edit of one module (pneumatics.py, inlined into mike_core's integrator) must recompile, not reuse."""

import os
import shutil
import subprocess
import sys

from mike_ros import _numba_cache

MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "mike_ros", "models")


def test_cache_dir_follows_every_model_source(tmp_path):
    models = tmp_path / "models"
    shutil.copytree(MODELS, models, ignore=shutil.ignore_patterns("__pycache__"))
    first = _numba_cache.cache_dir(str(models))
    assert first and os.path.isdir(first)
    assert _numba_cache.cache_dir(str(models)) == first  # same sources, same compiled code
    with open(models / "pneumatics.py", "a") as f:
        f.write("\n# an edit\n")
    second = _numba_cache.cache_dir(str(models))
    assert second != first and os.path.isdir(second)
    assert not os.path.exists(first)  # the stale cache is gone


def test_importing_mike_ros_points_numba_at_the_keyed_cache():
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    r = subprocess.run([sys.executable, "-c", "import mike_ros, numba, os; "
                        "print(os.environ['NUMBA_CACHE_DIR']); print(numba.config.CACHE_DIR)"],
                       env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    set_dir, numba_dir = r.stdout.split()
    import mike_ros

    models = os.path.join(os.path.dirname(mike_ros.__file__), "models")
    assert os.path.basename(set_dir) == "numba-" + _numba_cache.models_hash(models)
    assert numba_dir == set_dir
