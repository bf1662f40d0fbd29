# VGN/GIGA's clutter-removal benchmark, "packed" scenes (Breyer et al., CoRL 2020, VGN; Jiang et al.,
# RSS 2021, GIGA): 5 objects placed upright at random (a placement that touches a placed object is
# rejected; at most 12 placement attempts, so a round may hold fewer), on a 30 cm square workspace;
# a round (= a trial) ends when the workspace is clear, when the policy finds no grasp, or after 2
# consecutive failed grasps. Reported as GIGA does: GSR and DR, mean ± std over 5 seeds x 100 rounds
# (report.seeds: trials 0-99, 100-199, ... of the condition), with benchbin's cluster-bootstrap
# intervals over rounds beside them and GIGA's Table I (packed column) under ours.
#
#   benchbin run protocols/vgn-packed.yaml --workers 2 --out results/vgn-packed
#   benchbin report results/vgn-packed
#
# Camera: GIGA's single side view (camera.views: giga_side; r = 0.6 m, theta = 60 deg, phi = -90 deg
# around the point 5 cm above the table's centre: GIGA's s/3 above its workspace floor, which lies 5 cm
# below its table), 640x480, fx = fy = 540 px, cx = 320,
# cy = 240 (VGN's/GIGA's CameraIntrinsic), with the Dex-Net noise as GIGA's "dex" option draws it
# (Gamma(1000, 0.001) per image; with probability 0.5 a Gaussian-process field of sigma 5 mm on a
# grid of one point per 4 px: GIGA's gp_scale 4). VGN's several views (6 on a circle, r = 0.6 m,
# theta = 30 deg, around VGN's workspace floor's centre, 5 cm below the table) instead:
#   --set camera.views=vgn_multi            (and --set camera.view_count=N for N views)
# Policies plan on the primary (first) view; a multi-view policy reads obs.views. benchbin's image
# policies (random, force-closure, dexnet-2.1) approach along the camera ray through the grasp pixel:
# from the side view that is a 60 deg side approach, and most of random's and force-closure's grasps
# then hit the table (README: VGN/GIGA clutter removal); --set camera.views=null gives them the
# Dex-Net camera (sampled 1-10 deg from vertical) instead. VGN and GIGA plan 6-DOF grasps.
#
# Objects: by default pybullet_data's random_urdfs test split (100 objects, fitted to the gripper),
# so that the protocol runs out of the box; it is NOT VGN's object set. VGN's/GIGA's own objects
# (downloaded with their data: data/urdfs/packed/train and data/urdfs/packed/test,
# each X.urdf beside the X_visual.obj and X_collision.obj it names, in metres) are used by pointing
# at the folder (absolute, or relative to this file):
#   --set 'objects={path: /data/vgn/urdfs/packed/test, layout: urdf, scale: 1.0, mass_from: urdf}'
# layout: urdf refuses a folder that is not that layout (a URDF naming a missing mesh, a mesh no URDF
# names, no URDF at all), naming the file; scale: 1.0 keeps the URDFs' own size (VGN's global scale
# is 1 for pile/packed; the scene then scales each placement by U(0.7, 0.9) as VGN does); mass_from: urdf
# takes the URDF's <mass> as VGN's pybullet does. Collision: the URDFs' <collision> meshes; visual
# meshes for rendering and grasp analysis; friction/contact tags ignored (sim.friction applies).
#
# Gripper: VGN's simulated Franka Panda hand (vgn/simulation.py Gripper, data/urdfs/panda/hand.urdf):
# max opening 0.08 m; finger depth 0.05 m (VGN's finger_depth, also what makes its 6 x 0.05 = 0.30 m
# workspace); pre-grasp 0.05 m back along the approach; retreat 0.1 m; 0.1 m/s; 20 N per finger (the
# URDF's effort limit). Finger breadth, thickness and the palm box are approximations of
# franka_description's hand and finger meshes (VGN's own hand meshes come with its data download).
benchbin: 5
name: vgn-packed
seed: 14
backend: {name: pybullet, execution: dynamic}
objects: {set: random_urdfs, split: test}
conditions:
  - {name: packed5, heap: {count: 5}, trials: 500}
sim:
  scene: packed
  workspace_size_m: 0.30
stop: {consecutive_failures: 2, no_grasp: end, max_attempts: 50, failures_on: any}  # VGN: 2 failures in a row, any object
camera:
  views: giga_side
  focal_px: [540.0, 540.0]
  width_px: 640
  height_px: 480
  cx: 320.0
  cy: 240.0
noise: {enabled: true, gamma_shape: 1000.0, gamma_scale: 0.001, gp_sigma_m: 0.005, gp_grid_px: 4, gp_prob: 0.5}
gripper:
  max_width_m: 0.08
  finger_length_m: 0.05
  finger_breadth_m: 0.02
  finger_thickness_m: 0.01
  palm_size_m: [0.204, 0.063, 0.058]
  force_n: 20.0
  approach_m: 0.05
  lift_m: 0.1
  speed_m_s: 0.1
  hold_s: 0.0
policies:
  - random
  - force-closure
  - dexnet-2.1
report: {reference: random, paper: giga, seeds: 5}
