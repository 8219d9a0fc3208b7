"""Floor height profiles for Mike: level by default, step-downs of given height at given positions.

Units: metres. The floor is piecewise constant in x (the walking direction, along the slope when the model
has a slope gamma): ``height(x) = heights[k]`` for ``edges[k-1] <= x < edges[k]``. A step-down of height
``h`` at position ``x`` lowers everything beyond ``x`` by ``h`` (the experiment of paper Section IV-C,
Fig. 10: walk steadily, then step down once and continue on the lower level).

Only the swing foot sees the edges (its clearance and its heel strike use the height under the arc's
lowest point); the stance foot rolls on the level it landed on, so a foot that lands just before an edge
and rolls a few centimetres past it stays on its level (the arc rolls R * 0.3 rad ~ 4 cm per step).
"""

import numpy as np

from mike_ros.errors import UserError


class Floor:
    """Piecewise-constant floor; ``Floor()`` is level at height 0."""

    def __init__(self, step_downs=(), leg_length=None):
        steps = []
        for item in step_downs:
            try:
                x, h = float(item[0]), float(item[1])
            except (TypeError, ValueError, IndexError):
                raise UserError(f"step-down {item!r} must be a pair (position m, height m)") from None
            if not np.isfinite(x) or not np.isfinite(h):
                raise UserError(f"step-down {item!r}: position and height must be finite numbers")
            if h < 0.0:
                raise UserError(f"step-down height {h} m is negative; give the drop as a positive number (a step-up is not modelled)")
            if leg_length is not None and h >= leg_length:
                raise UserError(f"step-down height {h} m is not smaller than the leg length {leg_length} m; give a drop below the leg length")
            steps.append((x, h))
        steps.sort()
        self.step_downs = tuple(steps)
        self.edges = np.array([x for x, _ in steps], dtype=float)
        heights = [0.0]
        for _, h in steps:
            heights.append(heights[-1] - h)
        self.heights = np.array(heights, dtype=float)

    def height(self, x):
        """Floor height [m] at position ``x`` [m]."""
        return float(self.heights[np.searchsorted(self.edges, x, side="right")])

    def __repr__(self):
        return f"Floor(step_downs={list(self.step_downs)!r})"
