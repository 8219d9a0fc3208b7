"""mike_ros: ROS 2 emulation of Delft's pneumatic biped Mike and the science behind it.

Wisse, Schwab, van der Linde, van der Helm, "How to Keep From Falling Forward: Elementary Swing Leg
Action for Passive Dynamic Walkers", IEEE T-RO 21(3), 2005.

The version lives in package.xml only; ``__version__`` reads it (installed copy or source tree).
"""

import pkgutil

# The rosidl-generated mike_ros.msg / mike_ros.srv live in the installed copy of this package. When the
# source tree comes first on sys.path (running from the repository root), extend the package path so
# that those generated modules are still found.
__path__ = pkgutil.extend_path(__path__, __name__)

from mike_ros._version import __version__  # noqa: E402,F401
from mike_ros import _numba_cache  # noqa: E402

_numba_cache.configure()
