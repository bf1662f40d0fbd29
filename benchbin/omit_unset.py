"""A pydantic base whose optional fields stay out of the dump while unset.

Protocol hashes, grasp-database keys and dataset manifests hash model dumps; a field named in
``_OMIT_WHEN_NONE`` is left out while it is None, so adding an optional setting changes no existing
hash (and --resume of runs made before it still works): list every new optional field there.
"""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, model_serializer


class OmitUnset(BaseModel):
    _OMIT_WHEN_NONE: ClassVar[tuple[str, ...]] = ()

    @model_serializer(mode="wrap")
    def _omit_unset(self, handler):
        out = handler(self)
        if isinstance(out, dict):
            for key in self._OMIT_WHEN_NONE:
                if out.get(key, ...) is None:
                    del out[key]
        return out
