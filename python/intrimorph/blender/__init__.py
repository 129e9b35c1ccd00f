"""Intrinsic morphs in Blender: ``.blend`` files whose shape keys play a morph, and an add-on.

:func:`write_blend` writes a morph's frames as one mesh object with a shape key per frame,
keyed so that scene frame k + 1 shows frame k. The add-on (:func:`register`,
:func:`unregister`) adds the operator ``object.intrimorph_morph`` (Object ▸ Animation ▸
Intrinsic Morph). Both need Blender's Python module ``bpy`` (``pip install
'intrimorph[blender]'``, Python 3.11 only) or Blender itself; without it they raise
:class:`BlenderNotAvailableError` (:func:`require_bpy` checks early, before any work).
Importing this package never imports ``bpy``.
"""

from __future__ import annotations

from ..errors import BlenderNotAvailableError, BlenderObjectError
from .blend_file import write_blend
from .scene import require_bpy


def register() -> None:
    """Registers the add-on's operator and its menu entry (Blender calls this on enable)."""
    from . import addon

    addon.register()


def unregister() -> None:
    """Removes what :func:`register` added (Blender calls this on disable)."""
    from . import addon

    addon.unregister()


__all__ = [
    "BlenderNotAvailableError",
    "BlenderObjectError",
    "register",
    "require_bpy",
    "unregister",
    "write_blend",
]
