"""A msgpack codec for ``zenoh-cli`` (PyPI ``zenoh-cli``, command ``zenoh``).

This package registers it under the entry-point groups
``zenoh_cli.codecs.decoders`` / ``.encoders`` as ``msgpack``, so with the
project installed (``pip install -e .``):

    zenoh --mode client --connect tcp/127.0.0.1:7447 get -s 'agm/mug/model' --decoder msgpack
    zenoh --mode client --connect tcp/127.0.0.1:7447 subscribe -k 'agm/mug/events' --decoder msgpack
    zenoh --mode client --connect tcp/127.0.0.1:7447 get -s 'agm/mug/mission' --encoder msgpack \\
          --decoder msgpack -v '{"text": "{ 1:robot r:room 1->r(in) }"}'

print each payload as one line of JSON (a bytes value, which the protocol
never sends, prints as ``{"$bytes": "<base64>"}``).
"""

from __future__ import annotations

import base64
import json

import msgpack


def _plain(o: object) -> dict[str, str]:
    if isinstance(o, bytes):
        return {"$bytes": base64.b64encode(o).decode()}
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def decode_msgpack(key: str, value: bytes) -> str:
    """msgpack bytes -> one line of JSON."""
    data = msgpack.unpackb(value, raw=False, strict_map_key=False)  # msgpack ships no stubs: Any
    return json.dumps(data, default=_plain, sort_keys=True)


def encode_msgpack(key: str, value: str) -> bytes:
    """JSON text -> msgpack bytes (for ``put`` / ``get -v``)."""
    packed: bytes = msgpack.packb(json.loads(value), use_bin_type=True)  # msgpack ships no stubs: Any
    return packed
