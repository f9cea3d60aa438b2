# Point cloud to the world frame (rtl_sensing.cloud.CloudConfig). Units: m, s.
# Region of interest: relative to the estimated base position, world-aligned axes.
max_age_s: 0.5              # s, a cloud older than this (now - stamp) is rejected (map keeps its last state)
future_tolerance_s: 0.1     # s, a cloud stamped later than now + this is rejected (a cloud may lead
                            # the estimate by a tick: topics of one tick arrive in any order)
range_min: 0.2              # m, min horizontal distance from the base
range_max: 6.0              # m, max horizontal distance from the base
z_min: -0.8                 # m, min height relative to the base (the ground is ~0.3 m below it)
z_max: 0.8                  # m, max height relative to the base
voxel_size: 0.03            # m, voxel grid side (0 = no downsampling); one mean point per voxel
min_points: 1               # fewer valid points than this = empty cloud
max_tilt: 0.35              # rad, reject clouds while the base is tilted more than this from the vertical
                            # (a push, a near fall: a small attitude error then makes false obstacles); 0: no limit
