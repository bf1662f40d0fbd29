"""The entry points of the feature baselines ``svm`` and ``rf``: the package's ``benchbin.policies``
entry points name ``benchbin_policies.gqcnn.feature_baselines:SVMPolicy`` and ``:RFPolicy``. The
policies are in ``policy.py``, their params in ``config.py``, what they are in ``README.md``.
"""

from .policy import RFPolicy, SVMPolicy

__all__ = ["SVMPolicy", "RFPolicy"]
