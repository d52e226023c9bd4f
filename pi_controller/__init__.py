"""pi_controller: the PI speed controller (pure core and, from issue 3, its rclpy node)."""
