"""The robot's camera path: the floor grid, what a view shows, the route, the gaze, the planner."""
