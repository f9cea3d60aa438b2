# State estimator (rtl_sensing.estimator.EstimatorConfig): Kalman filter of REFERENCE.md §7.
# Filter state [vx, vy, vz, h]: world-frame base velocity (m/s), base height above the ground (m).
# Units: m, s, m/s, m/s^2.
process_noise: [1.42e-5, 1.58e-5, 8.75e-5, 2.0e-5]   # Q diagonal, added per IMU sample (ref values)
measurement_noise_scale: 0.03                        # R = scale * diag(measurement_noise) (ref)
measurement_noise: [0.337, 0.149, 0.684, 0.68]       # leg-odometry vx, vy, vz and foot height (ref)
gravity: 9.81                 # m/s^2, subtracted from the world-frame specific force
initial_velocity_std: 0.1     # m/s, initial covariance
initial_height_std: 0.05      # m, initial covariance
initial_height: 0.30          # m, height reported until the first leg measurement
init_from_first_measurement: true   # the first leg measurement sets h (and v) directly
init_velocity_legs: 3         # stance legs that first measurement needs to set v too; fewer: v stays the IMU's
                              # (the walking start lands on one foot, whose joint rates read ~0.7 m/s)
max_dt: 0.05                  # s, a longer gap between IMU samples is integrated as this (counted)
min_stance_legs: 1            # feet in contact needed to correct; fewer -> predict only
leg_outlier_mps: 0.5          # m/s, with >= 3 stance legs drop a leg this far from their median velocity
desired_height: 0.30          # m, h of the desired state s_d (REFERENCE.md §1)
imu_timeout_s: 0.25           # s without an IMU sample: the attitude is stale (flagged in /state/odom) and the
                              # legs stop on four feet until re-armed; 0 = never. A lost IMU fell on 8 of 8 seeds
                              # within 2 s while walking; stopped, 0 of 8 (docs/safety.md)
