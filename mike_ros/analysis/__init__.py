"""Pure core: never imports rclpy."""
