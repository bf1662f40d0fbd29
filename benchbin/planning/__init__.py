"""Planning machinery the harness and the image policies share: image antipodal candidates as
features with their accept test (``candidates``), the cross-entropy method over them (``cem``) and
its vectorised Gaussian mixture (``mixture``).

The GQ-CNN policies (``policies/gqcnn``) plan with it and the Dex-Net 2.1 dataset's ``image_grasps``
draws its extra datapoints from the same candidate space, so neither imports the other. Numpy (and
scikit-learn's k-means, imported when a mixture is fitted) only: dataset workers run the candidate
sampler after a fork, where torch would hang.
"""
