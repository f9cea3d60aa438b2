# Flat world: a plane at z = 0 (group 0), no obstacles, same course as wild.yaml.
# Units: m, N, s. Everything not listed keeps the code defaults (terrain disabled, counts 0).
name: flat

waypoints: [[3.0, 1.3], [6.0, -0.65], [9.0, -1.8], [12.0, 0.5]]   # [x, y], m

terrain:
  enabled: false            # plane only

start:
  flat_radius: 0.8          # m
  drop: 0.005               # m, start height above the standing height

pushes: []
