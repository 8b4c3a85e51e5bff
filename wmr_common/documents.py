"""The JSON documents the graph publishes latched (run info, node configs, the sim's status).

Each is a JSON object with a ``kind`` (and, where its layout may change, a ``version``);
:func:`parse_document` checks both and returns the object. No ROS here.
"""

from __future__ import annotations

import json
from typing import Any


def parse_document(text: str, kind: str, what: str, version: int | None = None) -> dict[str, Any]:
    """The JSON object ``text`` if it is a ``kind`` document (of ``version``); else ValueError.

    ``what`` names the document in the message (``run info is not JSON: ...``).
    """
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} is not JSON: {exc}") from None
    if not isinstance(data, dict) or data.get("kind") != kind:
        raise ValueError(f"{what} is not a {kind} document")
    if version is not None and data.get("version") != version:
        raise ValueError(f"{what} version {data.get('version')!r} is not {version}")
    return data
