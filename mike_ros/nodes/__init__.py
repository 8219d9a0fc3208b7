"""rclpy shells: translate topics/parameters to the pure core; no physics, no control logic."""
