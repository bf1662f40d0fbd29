# What `benchbin: 3` has where version 4 differs: a protocol of version 3 is read with these values
# laid under what it sets (and an older protocol with them and the older overlays, the older winning).
# Version 4 makes training and planning follow gqcnn's 2017 configs and the papers where version 3
# did not (docs/protocol-versions.md, "Version 4"). Frozen: a new set of defaults is a new version
# with an overlay of its own, never an edit of this file.

# laid under train.config of a GQ-CNN training protocol (train.kind unset)
train_config:
  # Gamma and GP depth noise added to every training crop, even when the dataset's images were
  # rendered with that noise already (version 4, if_clean: only when they were rendered without it)
  depth_noise: always
  # fc5's bias drawn from the truncated normal of the weights (version 4: zero, as gqcnn)
  fc5_bias: truncated_normal
  # the last epoch's weights are kept (version 4: the epoch with the best validation AP)
  keep_best: null
# laid under train.baseline of an SVM/RF training protocol and classification.baseline (Table 1)
baseline_config:
  # fixed SVM C, gamma and rows per SVM, and the forest's features per split and leaf size
  # (version 4: swept on a split of the training rows; the paper's 50 estimators, 100 components
  # and depth 10 stay fixed)
  tune: false
# laid under the params of each policy of that name
policy_params:
  # the cross-entropy method's endpoint features at the contacts (version 4: at the open jaws, the
  # gripper's width apart, as gqcnn's grasp feature vector)
  gqcnn: {cem_endpoints: contacts}
  dexnet-2.0: {cem_endpoints: contacts}
  dexnet-2.1: {cem_endpoints: contacts}
  svm: {cem_endpoints: contacts}
  rf: {cem_endpoints: contacts}
