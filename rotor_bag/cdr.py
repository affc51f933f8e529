"""CDR bytes to messages from the definitions stored in the bag, without ROS.

Every MCAP bag of the ``ros2`` profile carries, per channel, the full definition of its
message type (the schema, ``ros2msg`` text or ``ros2idl``). The bag tools decode from it
with ``rosbags``' pure-Python typesystem, so reviewing a bag needs no ROS installation
(issue 26). Measured on a 60 s TRMS bag (150 184 messages, docs/recording.md,
``benchmarks/decode.py``): rosbags 110 000 messages/s, ``mcap_ros2``'s decoder 87 000,
rclpy's C type support 63 000.

The decoded messages are rosbags' dataclasses: the ROS field names, sequences of numbers
as numpy arrays, ``byte`` fields as ``int``. :func:`fields` lists a message's fields
(for the CSV export's flattening).

A bag's schema is not trusted further than its bytes: the contract's topics are read by
field name, so their stored definition must be ROS 2's own (compared, parsed, with
rosbags' copy of Kilted's messages); a longer schema than any ROS message needs is
refused before it is parsed.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from rotor_base.bounded import clip

#: The longest schema text parsed [bytes]. Our longest (rcl_interfaces ParameterEvent and
#: its dependencies) is about 9 KB; a schema is parsed once per topic, and parsing a
#: hostile one of the record limit's size (512 MiB) would take minutes.
MAX_SCHEMA_BYTES = 1 << 20


class SchemaError(ValueError):
    """A bag's stored message definition cannot be parsed, or lies about a known type."""


@functools.cache
def _reference() -> Any:
    """ROS 2's own message definitions (rosbags' copy of Kilted's)."""
    return get_typestore(Stores.ROS2_KILTED)


def _parse(name: str, encoding: str, data: bytes) -> dict[str, Any]:
    if len(data) > MAX_SCHEMA_BYTES:
        raise SchemaError(f"the schema of {clip(name)} is {len(data)} bytes: more than "
                          f"{MAX_SCHEMA_BYTES} (no ROS message definition is that long)")
    try:
        text = data.decode("utf-8")
        if encoding == "ros2msg":
            return dict(get_types_from_msg(text, name))
        if encoding == "ros2idl":
            return dict(get_types_from_idl(text))
    except Exception as err:   # rosbags' parser raises its own and anything on bad text
        raise SchemaError(f"the schema of {clip(name)} does not parse as {encoding}: "
                          f"{str(err).splitlines()[0][:120] if str(err) else type(err).__name__}"
                          ) from err
    raise SchemaError(f"the schema of {clip(name)} is encoded as '{clip(encoding)}': "
                      "expected ros2msg or ros2idl")


def decoder(name: str, encoding: str, data: bytes, known: bool) -> Callable[[bytes], Any]:
    """The function that decodes one message of type ``name`` from its CDR bytes.

    Parameters
    ----------
    name : str
        The type, ``pkg/msg/Type``.
    encoding, data : str, bytes
        The bag's schema record for it (``ros2msg`` or ``ros2idl`` text).
    known : bool
        The type is one whose fields the tools read (a contract topic's): its stored
        definition, and that of every type it uses, must be ROS 2's own.

    Raises
    ------
    SchemaError
        The schema is too long, does not parse, does not define ``name``, or (``known``)
        defines it, or a type it uses, otherwise than ROS 2 does.
    """
    types = _parse(name, encoding, data)
    if name not in types:
        raise SchemaError(f"the schema of {clip(name)} does not define it")
    if known:
        ref = _reference().fielddefs
        for typename, definition in types.items():
            if typename in ref and _fields_of(definition) != _fields_of(ref[typename]):
                raise SchemaError(f"the bag's definition of {clip(typename)} is not ROS 2's "
                                  "(its fields differ): its messages cannot be read as that "
                                  "type")
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(types)
    except Exception as err:    # a definition that names a type it does not define
        raise SchemaError(f"the schema of {clip(name)} is incomplete: "
                          f"{str(err).splitlines()[0][:120]}") from err

    msgdef = store.get_msgdef(name)

    def decode(raw: bytes) -> Any:
        # rosbags' own deserialize_cdr refuses more than 3 bytes after the message; rclpy's
        # serialize_message leaves 8 (its buffer's slack), and rclpy and mcap_ros2 read
        # such bytes as ROS does: ignored. So the generated function itself, on the
        # encapsulation's byte order.
        head = bytes(raw[:2])
        if len(raw) < 4 or head not in (b"\x00\x00", b"\x00\x01"):
            raise SchemaError("not CDR (encapsulation)")
        func = msgdef.deserialize_cdr_le if head[1] else msgdef.deserialize_cdr_be
        return func(raw[4:], 0, msgdef.cls, store)[0]
    return decode


def _fields_of(definition: Any) -> Any:
    """A parsed definition's fields (constants aside: they are not in the bytes)."""
    return definition[1]


def fields(msg: Any) -> list[str] | None:
    """The field names of a decoded message, in order; ``None`` for a plain value."""
    if not dataclasses.is_dataclass(msg) or isinstance(msg, type):
        return None
    # rosbags' classes list their constants (and __msgtype__) as ClassVar fields too.
    return [f.name for f in dataclasses.fields(msg) if "ClassVar" not in str(f.type)]
