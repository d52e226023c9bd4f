"""Running the ROS 2 loop: isolated environments, child processes, and a monitor node."""
