"""delay_relay: the delay and loss channel (pure core and, from issue 3, its rclpy node)."""
