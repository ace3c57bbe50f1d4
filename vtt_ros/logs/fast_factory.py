"""A write-only rosbags message factory that shares default sub-messages (bag writing hot path).

:class:`msg_adapters.factory.RosbagsFactory` builds every omitted field afresh (a Marker has six nested
defaults: lifetime, texture, mesh file, ...), which dominates bag writing. Messages that are serialised right
away never mutate those defaults, so this factory builds each default once per type and reuses it. Do not use
it for messages that are modified after creation.
"""

from __future__ import annotations

from typing import Any

from msg_adapters.factory import RosbagsFactory, jazzy_typestore


class SharedDefaultsFactory(RosbagsFactory):
    """RosbagsFactory whose omitted nested-message fields reuse one cached default per message type."""

    def __init__(self, typestore: Any) -> None:
        super().__init__(typestore)
        self._nested_defaults: dict[str, Any] = {}

    def _default(self, desc: tuple) -> Any:
        nodetype, detail = desc
        if int(nodetype) != 2:  # base values and sequences are cheap to build
            return super()._default(desc)
        cached = self._nested_defaults.get(detail)
        if cached is None:
            cached = self._nested_defaults[detail] = super()._default(desc)
        return cached


def write_factory() -> SharedDefaultsFactory:
    """A shared-defaults factory for the Jazzy type store (one per writer)."""
    return SharedDefaultsFactory(jazzy_typestore())
