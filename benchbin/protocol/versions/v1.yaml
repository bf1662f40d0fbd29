# What `benchbin: 1` has where version 2 differs: a protocol of version 1 is read with these values
# (and the overlays of later versions, the older winning) laid under what it sets. They are the five
# defaults that changed on 24 December 2026 while the version stayed 1, at their values before that
# day; the shipped models' dataset and training protocols were made with them. Frozen: a new set of
# defaults is a new version with an overlay of its own, never an edit of this file.

# the fingertips 5 mm past the grasp centre (version 2: 10 mm, under the whole 20 mm pad)
gripper: {finger_tip_beyond_m: 0.005}
# the judge's friction draws: sigma 0.1, redrawn outside [0, 1] (version 2: the supplement's
# variance 0.1, sigma 0.316, clipped at zero, as dex-net draws them)
quality: {uncertainty: {friction_sigma: 0.1, friction_draw: truncate}}
# the stop rule: 5 failed attempts in a row on any object (version 2: per target object, the paper's)
stop: {failures_on: any}
# backend params, by backend name, laid under backend.params
backend_params:
  # the table a fixed multibody (version 2: a static rigid body), and the fingers stopped when every
  # joint reports under 1 mm/s (version 2: when the jaw gap stalls)
  pybullet: {static_maximal_coordinates: false, close_stop: joint_velocity}
  sapien: {close_stop: joint_velocity}
