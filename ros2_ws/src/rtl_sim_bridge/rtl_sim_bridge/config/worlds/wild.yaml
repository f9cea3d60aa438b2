# The wild course (read by rtl_sim_bridge.world.load_world_config; a seed picks the layout).
# Units: m, kg, N, s, rad. World frame: x along the course, y left, z up; the robot starts at
# the origin facing +x. Obstacles keep `obstacles.path_clearance` from the straight segments
# origin -> waypoint 1 -> ... -> waypoint 4.
name: wild

waypoints: [[3.0, 1.3], [6.0, -0.65], [9.0, -1.8], [12.0, 0.5]]   # [x, y], m

terrain:
  enabled: true
  x_range: [-2.0, 15.0]     # m, height-field extent (no ground outside it)
  y_range: [-4.0, 4.0]      # m
  resolution: 0.05          # m, grid spacing (341 x 161 points)
  base_thickness: 0.1       # m, solid below the lowest point
  flat_x: 1.5               # m, exactly flat (z = 0) for x < flat_x
  ramp: 0.5                 # m, blend from flat to rough (also around the start circle)
  friction: 1.0             # ground friction (the feet's 0.7 wins by priority)
  rough:
    amplitude: 0.025        # m, peak |height| of the smooth noise
    wavelength: 0.8         # m, lattice spacing of the first octave
    octaves: 2
    persistence: 0.5        # amplitude ratio between octaves
  cobblestones:
    enabled: true
    x_range: [4.0, 6.5]     # m, patch on the segment (3, 1.3) -> (6, -0.65)
    y_range: [-1.5, 1.5]    # m
    spacing: 0.2            # m, cobble grid
    jitter: 0.03            # m, random offset of each cobble
    radius: [0.07, 0.1]     # m
    height: [0.015, 0.04]   # m, added to the rough ground

start:
  flat_radius: 0.8          # m, flat and free around the origin
  drop: 0.005               # m, start height above the standing height

obstacles:
  x_range: [2.0, 13.5]      # m, placement area
  y_range: [-3.5, 3.5]      # m
  path_clearance: 0.6       # m, min horizontal gap from a footprint to the path segments
  near_path_distance: 2.0   # m, "near" obstacles have a gap in [path_clearance, this]
  near_path_fraction: 0.5   # share of obstacles placed near the path
  min_gap: 0.3              # m, min gap between obstacle footprints
  rocks:
    count: 8
    radius: [0.15, 0.3]     # m, horizontal semi-axes (0.3-0.6 m across)
    height: [0.15, 0.4]     # m, above the ground
    box_fraction: 0.3       # share of box rocks (rest ellipsoids)
  trees:
    count: 6
    radius: [0.1, 0.2]      # m
    height: [2.0, 4.0]      # m

stones:
  count: 20
  x_range: [2.0, 13.5]      # m, placement area (the path included: stones are movable)
  y_range: [-3.0, 3.0]      # m
  mass: [0.2, 2.0]          # kg
  density: 2600.0           # kg/m^3, sets the size from the mass (~4-9 cm across)
  flatness: [0.5, 0.8]      # height / width
  ellipsoid_fraction: 0.5   # share of ellipsoids (rest boxes)
  friction: 0.8
  damping: 0.01             # free-joint damping (N s/m, N m s/rad): stops endless rocking
  min_gap: 0.1              # m, to other stones and obstacles
  sleep: true               # start asleep (MuJoCo sleeping) until touched; placed 2 mm above ground
  sleep_tolerance: 0.01     # MuJoCo sleep velocity tolerance

icy_patches:
  count: 2
  half_size: [0.3, 0.6]     # m, half side of each rectangle
  lateral_offset: 0.3       # m, max offset of a patch centre from the path
  friction: 0.3             # sliding friction of the ice (priority 2 beats the feet); measured:
                            # the trot falls on mu 0.1-0.2 ice and walks on 0.3 (ENGINEERING notes)
  thickness: 0.01           # m, ice box thickness (the ground below is recessed by this)
  blend: 0.3                # m, levelled ring around a patch

# External pushes on the base, applied by the simulator: start (sim time, s), force (world, N),
# duration (s).
pushes:
  - {time_s: 12.0, force_n: [0.0, 40.0, 0.0], duration_s: 0.2}
  - {time_s: 25.0, force_n: [0.0, -40.0, 0.0], duration_s: 0.2}
