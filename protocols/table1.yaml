# The paper's Table 1: accuracy and AP of four grasp classifiers on the eps = 0.9 Dex-Net 2.1
# dataset's 80/20 image-wise validation split (seed 21: the split the 2.1 training protocols use),
# beside the paper's numbers. SVM and RF are fitted here on 100 principal components of the
# Dex-Net 2.0 GQ-CNN's fc4 features; "supervised" is trained from scratch on the same data (built
# first when missing), "transfer" the Dex-Net 2.0 model fine-tuned on the same data (built first when
# missing; the shipped dexnet-2.1 policy model also trains on image candidates, so it is not this one).
#   benchbin run protocols/table1.yaml --out results/table1 ; benchbin report results/table1
benchbin: 5
name: table1
seed: 21
classification:
  dataset:
    path: ../results/dexnet21-eps0.9-cal8k
    protocol: dataset-dexnet21.yaml
    set: ["dataset.eps=0.9", "dataset.rollouts=8000", "noise.table_calibration=true"]
  split: image
  val_fraction: 0.2
  paper: table1
  classifiers:
    - {label: SVM, kind: svm, model: ../models/dexnet-2.0.json, build: train-dexnet20.yaml}
    - {label: RF, kind: rf, model: ../models/dexnet-2.0.json, build: train-dexnet20.yaml}
    - {label: GQ-CNN supervised, kind: gqcnn, model: ../results/models/dexnet-2.1-supervised.json,
       build: train-dexnet21-supervised.yaml}
    - {label: GQ-CNN transfer, kind: gqcnn, model: ../results/models/dexnet-2.1-transfer.json,
       build: train-dexnet21-transfer.yaml}
