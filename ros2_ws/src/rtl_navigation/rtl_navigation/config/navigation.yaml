# Navigation (rtl_navigation.nav_config.NavigationConfig). Units: m, s, rad, rad/s.
# Every position is in the odom (world) frame.

map:                          # BEV height grid and occupancy (bev_map.py)
  resolution: 0.05            # m, cell side
  x_range: [-2.0, 15.0]       # m, window along x (covers the wild course)
  y_range: [-4.0, 4.0]        # m, window along y
  follow_robot: false         # rolling window: shift to keep the robot recenter_margin inside
  recenter_margin: 2.0        # m
  body_clearance: 0.12        # m, cell higher than this above the local ground = obstacle
                              #   (rocks are >= 0.15 m; stones <= ~0.09 m and cobbles are stepped on)
  ground_window: 1.0          # m, local ground = lowest known cell in this square window
                              #   (must be wider than the largest obstacle)
  inflation_radius: 0.20      # m, obstacles grown by the robot's half width
  min_points_per_cell: 1      # points before a cell counts as known
  max_age_s: 0.5              # s, older clouds are not fused (map kept)
  blind_after_s: 1.0          # s, stop (status 'blind') while the newest fused cloud is older (camera dead); 0 = never
  future_tolerance_s: 0.1     # s, clouds stamped later than now + this are not fused (topics of one
                              # tick may arrive in any order: a cloud can lead the clock by a tick)

costmap:                      # Fast Marching cost map (costmap.py)
  unknown_mode: optimistic    # optimistic: unknown = free; pessimistic: unknown at unknown_speed
  unknown_speed: 0.25         # pessimistic: relative speed in unknown cells (0 = impassable)
  proximity_weight: 1.0       # m-equivalent cost at an obstacle's (inflated) edge
  proximity_radius: 0.5       # m, obstacle term fades to 0 at this distance
  obstacle_cost: 100.0        # added above the largest distance for blocked/unreachable cells
  goal_radius: 0.1            # m, fast marching starts on this circle around the goal
  goal_snap_radius: 0.5       # m, goal inside an obstacle -> nearest free cell within this, else unreachable
  robot_snap_radius: 0.5      # m, robot inside an inflated obstacle -> look this far for a reachable cell
  band_margin: 1.0            # m, march only to the robot's distance + the planner's reach + 2x this (0: all)

planner:                      # candidate splines (planner.py, REFERENCE.md §6)
  step_sizes: [0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5, 1.7, 1.9, 2.1]   # m, spline end distances
  heading_span: 0.5           # rad, end bearings in [-span, span]
  n_headings: 5
  end_direction_span: 0.2     # rad, end tangent relative to the bearing
  n_end_directions: 5
  vx: 0.4                     # m/s, forward speed reference
  vx_rate_limit: 0.5          # m/s^2, |d vx/dt| at the start and when braking at the last waypoint
                              # (a step of 0.4 m/s is the edge of the teacher's safety set)
  horizon_s: 1.5              # s, cost summed over vx * horizon_s of arc length
  sample_spacing: 0.05        # m, arc length between cost samples
  terminal_weight: 1.0        # weight of the cost at the horizon's end
  wz_lookahead: 0.2           # m, wz = vx * heading change over this arc / this arc
  wz_max: 0.7                 # rad/s, |wz| clip
  wz_rate_limit: 1.0          # rad/s^2, |d wz/dt| limit (turning steps make the robot fall)
  replan_hz: 5.0              # Hz, re-planning rate
  path_points: 30             # poses in the published path

waypoints:                    # the course (waypoints.py)
  waypoints: [[3.0, 1.3], [6.0, -0.65], [9.0, -1.8], [12.0, 0.5]]   # [x, y], m
  reach_radius: 0.5           # m
  skip_unreachable_after_s: 0.0   # s, skip a waypoint unreachable this long (0 = never: stop and report)
