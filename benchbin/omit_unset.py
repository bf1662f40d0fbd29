"""A pydantic base whose optional fields stay out of the dump while unset.

Protocol hashes, grasp-database keys and dataset manifests hash model dumps; a field named in
``_OMIT_WHEN_NONE`` is left out while it is None, so adding an optional setting changes no existing
hash (and --resume of runs made before it still works): list every new optional field there. A new
field whose default is not what came before it goes in ``_OMIT_WHEN_LEGACY`` with the value that
reproduces the behaviour of before: left out of the dump while it holds that value, so a protocol
that pins the old behaviour hashes as it did.
"""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, model_serializer


class OmitUnset(BaseModel):
    _OMIT_WHEN_NONE: ClassVar[tuple[str, ...]] = ()
    _OMIT_WHEN_LEGACY: ClassVar[dict[str, object]] = {}

    @model_serializer(mode="wrap")
    def _omit_unset(self, handler):
        out = handler(self)
        if isinstance(out, dict):
            for key in self._OMIT_WHEN_NONE:
                if out.get(key, ...) is None:
                    del out[key]
            for key, legacy in self._OMIT_WHEN_LEGACY.items():
                if key in out and out[key] == legacy:
                    del out[key]
        return out
