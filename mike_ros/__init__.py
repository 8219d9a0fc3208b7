"""mike_ros: ROS 2 emulation of Delft's pneumatic biped Mike and the science behind it.

Wisse, Schwab, van der Linde, van der Helm, "How to Keep From Falling Forward: Elementary Swing Leg
Action for Passive Dynamic Walkers", IEEE T-RO 21(3), 2005.

The version lives in package.xml only; ``__version__`` reads it (installed copy or source tree).
"""

from mike_ros._version import __version__  # noqa: F401
