"""The GQ-CNN policies ``gqcnn``, ``dexnet-2.0``, ``dexnet-2.1`` and the feature baselines ``svm`` and
``rf``: the registry's entry points. Their params are ``config.py``, the policies ``policy.py``, the
shipped models ``models.py``, what each is and how it was trained ``README.md``; the planning
machinery they share with the harness is ``benchbin.planning``.
"""

from .policy import DexNet20Policy, DexNet21Policy, GQCNNPolicy, RFPolicy, SVMPolicy

__all__ = ["GQCNNPolicy", "DexNet20Policy", "DexNet21Policy", "SVMPolicy", "RFPolicy"]
