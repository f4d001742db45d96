"""Model strings are checked before a parser sees them: nothing in them may reach the file system or the network."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from ..errors import InvalidGraspError


def parse_checked(kind: str, text: str, field: str | None = None) -> ET.Element:
    """The XML root of a URDF (``<robot>``) or MJCF (``<mujoco>``) string, with DOCTYPE, entities and includes refused;
    errors name ``field`` (default ``hand.<kind>``)."""
    field = field or f"hand.{kind}"
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise InvalidGraspError("DOCTYPE and entity declarations are not allowed in a model string", field=field)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InvalidGraspError(f"malformed XML: {exc}", field=field) from exc
    expected = "robot" if kind == "urdf" else "mujoco"
    if root.tag != expected:
        what = "a URDF's" if kind == "urdf" else "an MJCF's"
        raise InvalidGraspError(f"{what} root element is <{expected}>, not <{root.tag}>", field=field)
    if any(el.tag.endswith("include") for el in root.iter()):
        raise InvalidGraspError("includes of other files are not allowed (send one self-contained model)", field=field)
    return root
