"""Measurements that make a finding: the dynamic gripper's fidelity, image policies, the supervisor's
clearance, real images, the rig soak."""
