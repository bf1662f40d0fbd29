"""Protocols: typed schema and loading."""

from .load import load_protocol, load_protocol_dict, validate_protocol
from .schema import Condition, PolicyEntry, Protocol

__all__ = ["Condition", "PolicyEntry", "Protocol", "load_protocol", "load_protocol_dict", "validate_protocol"]
