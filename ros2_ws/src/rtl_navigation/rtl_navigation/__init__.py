"""BEV height map, occupancy, Fast-Marching cost map and the candidate-spline planner."""
