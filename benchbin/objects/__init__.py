"""Object sets and mesh assets."""

from .asset import ObjectAsset
from .sets import ObjectSet, open_object_set

__all__ = ["ObjectAsset", "ObjectSet", "open_object_set"]
