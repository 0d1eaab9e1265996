"""Vehicle simulators: the Python quadrotor, JSBSim F-16, and the lockstep simulator server."""
