"""glTF and GLB through pygltflib: every index, count, offset and size checked as it is used,
and the files a glTF file brings along confined to its folder."""

from __future__ import annotations

import base64
import binascii
import warnings
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import MeshFormatError
from ..mesh import FloatArray, IndexArray
from .shared import quoted, reason_of, shown

_COMPONENT_TYPES = {
    5120: np.int8,
    5121: np.uint8,
    5122: np.int16,
    5123: np.uint16,
    5125: np.uint32,
    5126: np.float32,
}
_INDEX_COMPONENT_TYPES = (5121, 5123, 5125)
_TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_TRIANGLES = 4
_PRIMITIVE_MODES = range(7)  # points, lines, line loop, line strip, triangles, strip, fan


def gltf_resource(gltf: Path, uri: str, element: str) -> Path:
    """The file a glTF ``uri`` (of a buffer or an image; not a ``data:`` URI) names,
    beside the glTF file: refused with a :class:`MeshFormatError` naming ``element`` and
    the uri when it is a URL or an absolute path, contains ``..``, or resolves (through
    symbolic links) outside the glTF file's folder — a file may only bring along what
    lies next to it."""
    from urllib.parse import unquote, urlsplit

    refusal = f"{gltf}: {element}.uri {quoted(uri)}"
    if urlsplit(uri).scheme:
        raise MeshFormatError(
            f"{refusal} is a URL or a drive path: intrimorph reads only files beside the glTF file"
        )
    name = unquote(uri).replace("\\", "/")
    relative = PurePosixPath(name)
    if not name or "\0" in name or relative.is_absolute():
        raise MeshFormatError(
            f"{refusal} is not a relative file name: intrimorph reads only files beside the "
            "glTF file"
        )
    if ".." in relative.parts:
        raise MeshFormatError(f"{refusal} contains '..': it may not leave the glTF file's folder")
    folder = gltf.parent
    file = folder.joinpath(*relative.parts)
    try:
        inside = file.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError):  # a loop of symbolic links
        inside = False
    if not inside:
        raise MeshFormatError(f"{refusal} resolves outside the glTF file's folder")
    return file


def _data_uri(gltf: Path, uri: str, element: str) -> bytes:
    """The bytes of a ``data:`` URI, decoded strictly: base64 with no stray character, or
    percent-encoding."""
    from urllib.parse import unquote_to_bytes

    header, comma, payload = uri.partition(",")
    if not comma:
        raise MeshFormatError(f"{gltf}: {element}.uri is a data URI without ','")
    if header.endswith(";base64"):
        try:
            return base64.b64decode(payload, validate=True)
        except binascii.Error as error:
            raise MeshFormatError(
                f"{gltf}: {element}.uri is a data URI whose base64 is malformed ({error})"
            ) from None
    return unquote_to_bytes(payload)


class _GltfDocument:
    """A parsed glTF file with every index, count, offset and size checked as it is
    used: a malformed file gives a MeshFormatError naming the element (``accessors[7]``)."""

    def __init__(self, gltf: Any, path: Path) -> None:
        self.gltf, self.path = gltf, path
        self.buffers: dict[int, bytes] = {}

    def fail(self, message: str) -> MeshFormatError:
        return MeshFormatError(f"{self.path}: {message}")

    def array(self, name: str) -> list[Any]:
        value = getattr(self.gltf, name, None)
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(f"'{name}' is not a list")
        return value

    def whole(self, value: Any, element: str) -> int:
        """A count, offset or length: a whole number ≥ 0."""
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise self.fail(f"{element} is {shown(value)}, not a whole number ≥ 0")
        return value

    def item(self, name: str, index: Any, element: str) -> tuple[int, Any]:
        """The entry ``name[index]`` that ``element`` refers to."""
        items = self.array(name)
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(items):
            raise self.fail(
                f"{element} refers to {name}[{shown(index)}], but the file has {len(items)} {name}"
            )
        return index, items[index]

    def buffer(self, index: int) -> bytes:
        if index not in self.buffers:
            self.buffers[index] = self._buffer_bytes(index)
        return self.buffers[index]

    def _buffer_bytes(self, index: int) -> bytes:
        element = f"buffers[{index}]"
        buffer = self.array("buffers")[index]
        uri = getattr(buffer, "uri", None)
        if uri is None:
            blob = self.gltf.binary_blob()
            if index != 0 or blob is None:
                raise self.fail(f"{element} has no uri and the file no binary chunk")
            data = bytes(blob)
        elif not isinstance(uri, str):
            raise self.fail(f"{element}.uri is not a string")
        elif uri.startswith("data:"):
            data = _data_uri(self.path, uri, element)
        else:
            file = gltf_resource(self.path, uri, element)
            try:
                if not file.is_file():
                    raise self.fail(f"{element} refers to missing file {quoted(uri)}")
                data = file.read_bytes()
            except OSError as error:
                raise self.fail(f"{element}: cannot read {quoted(uri)}: {error.strerror}") from None
        length = getattr(buffer, "byteLength", None)
        if length is None:
            return data
        length = self.whole(length, f"{element}.byteLength")
        if len(data) < length:
            raise self.fail(
                f"{element} holds {len(data)} bytes but its byteLength is {length} (truncated?)"
            )
        return data[:length]

    def accessor(
        self, index: Any, element: str, *, kind: str | None = None, count: int | None = None
    ) -> npt.NDArray[np.float64]:
        """The values of the accessor ``element`` refers to, (count, width) float64; of
        type ``kind`` and ``count`` elements when given."""
        index, accessor = self.item("accessors", index, element)
        where = f"accessors[{index}]"
        if getattr(accessor, "sparse", None) is not None:
            raise self.fail(f"{where} is sparse, which is not supported")
        component = getattr(accessor, "componentType", None)
        if isinstance(component, bool) or component not in _COMPONENT_TYPES:
            raise self.fail(
                f"{where}.componentType {shown(component)} is not one of "
                f"{', '.join(map(str, _COMPONENT_TYPES))}"
            )
        shape = getattr(accessor, "type", None)
        if not isinstance(shape, str) or shape not in _TYPE_SIZES:
            raise self.fail(f"{where}.type {shown(shape)} is not one of {', '.join(_TYPE_SIZES)}")
        if kind is not None and shape != kind:
            raise self.fail(f"{where} is {shape}, but {element} must be {kind}")
        length = self.whole(getattr(accessor, "count", None), f"{where}.count")
        if count is not None and length != count:
            raise self.fail(f"{where} has {length} elements, but {element} needs {count}")
        width = _TYPE_SIZES[shape]
        view_index = getattr(accessor, "bufferView", None)
        if view_index is None:
            if count is None:
                raise self.fail(f"{where} has no bufferView (no data)")
            return np.zeros((length, width))  # all zeros, as glTF defines it
        view_index, view = self.item("bufferViews", view_index, f"{where}.bufferView")
        view_where = f"bufferViews[{view_index}]"
        buffer_index, _ = self.item(
            "buffers", getattr(view, "buffer", None), f"{view_where}.buffer"
        )
        data = self.buffer(buffer_index)
        view_offset = self.whole(getattr(view, "byteOffset", None) or 0, f"{view_where}.byteOffset")
        view_length = self.whole(getattr(view, "byteLength", None), f"{view_where}.byteLength")
        if view_offset + view_length > len(data):
            raise self.fail(
                f"{view_where} (bytes {view_offset} to {view_offset + view_length}) reaches past "
                f"the end of buffers[{buffer_index}] ({len(data)} bytes)"
            )
        dtype = np.dtype(_COMPONENT_TYPES[component]).newbyteorder("<")
        size = dtype.itemsize * width
        stride = getattr(view, "byteStride", None)
        stride = size if stride is None else self.whole(stride, f"{view_where}.byteStride")
        if stride < size:
            raise self.fail(
                f"{view_where}.byteStride {stride} is smaller than an element of {where} "
                f"({size} bytes)"
            )
        offset = self.whole(getattr(accessor, "byteOffset", None) or 0, f"{where}.byteOffset")
        end = offset + stride * (length - 1) + size if length else offset
        if end > view_length:
            raise self.fail(
                f"{where} ({length} × {shape} from byte {offset}) reaches past the end of "
                f"{view_where} ({view_length} bytes; truncated file?)"
            )
        raw = np.ndarray(
            (length, width),
            dtype=dtype,
            buffer=data,
            offset=view_offset + offset,
            strides=(stride, dtype.itemsize),
        )
        values: npt.NDArray[np.float64] = raw.astype(np.float64)
        return values

    def triangles(self, primitive: Any, element: str, vertex_count: int) -> IndexArray:
        indices = getattr(primitive, "indices", None)
        if indices is None:
            triangles = np.arange(vertex_count, dtype=np.int64)
        else:
            _, accessor = self.item("accessors", indices, f"{element}.indices")
            component = getattr(accessor, "componentType", None)
            if component not in _INDEX_COMPONENT_TYPES or isinstance(component, bool):
                raise self.fail(
                    f"accessors[{indices}] ({element}.indices) must hold unsigned integers "
                    f"(componentType {', '.join(map(str, _INDEX_COMPONENT_TYPES))})"
                )
            values = self.accessor(indices, f"{element}.indices", kind="SCALAR")
            triangles = values.astype(np.int64).reshape(-1)
            if len(triangles) and int(triangles.max()) >= vertex_count:
                raise self.fail(
                    f"accessors[{indices}] ({element}.indices) holds vertex "
                    f"{int(triangles.max())}, but the primitive has {vertex_count} vertices"
                )
        if len(triangles) % 3:
            raise self.fail(f"{element}: the triangle index list is not a multiple of 3")
        return triangles

    def matrix(self, node: Any, element: str) -> npt.NDArray[np.float64]:
        """The node's local transform: its matrix (16 numbers, column-major) or its
        translation (3), rotation (a quaternion, 4) and scale (3)."""
        given = getattr(node, "matrix", None)
        if given is not None:
            matrix: npt.NDArray[np.float64] = self.numbers(given, 16, f"{element}.matrix")
            transposed: npt.NDArray[np.float64] = matrix.reshape(4, 4).T  # column-major
            return transposed
        t = self.numbers(
            getattr(node, "translation", None) or [0.0, 0.0, 0.0], 3, f"{element}.translation"
        )
        x, y, z, w = self.numbers(
            getattr(node, "rotation", None) or [0.0, 0.0, 0.0, 1.0], 4, f"{element}.rotation"
        )
        s = self.numbers(getattr(node, "scale", None) or [1.0, 1.0, 1.0], 3, f"{element}.scale")
        rotation = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        m = np.eye(4)
        m[:3, :3] = rotation * s
        m[:3, 3] = t
        return m

    def numbers(self, value: Any, count: int, element: str) -> npt.NDArray[np.float64]:
        if (
            not isinstance(value, list)
            or len(value) != count
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        ):
            raise self.fail(f"{element} must be a list of {count} numbers")
        numbers = np.array(value, dtype=np.float64)
        if not np.isfinite(numbers).all():
            raise self.fail(f"{element} holds a number that is not finite")
        return numbers

    def roots(self) -> list[tuple[int, str]]:
        """The root nodes of the default scene, each with the element naming it."""
        nodes = self.array("nodes")
        if not self.array("scenes"):
            # No scene: every node that is no other node's child is a root.
            children = {
                child
                for node in nodes
                for child in (getattr(node, "children", None) or [])
                if isinstance(child, int)
            }
            return [(k, f"nodes[{k}]") for k in range(len(nodes)) if k not in children]
        scene = getattr(self.gltf, "scene", None)
        scene_index, chosen = self.item("scenes", 0 if scene is None else scene, "scene")
        listed = getattr(chosen, "nodes", None) or []
        if not isinstance(listed, list):
            raise self.fail(f"scenes[{scene_index}].nodes is not a list")
        element = f"scenes[{scene_index}].nodes"
        return [(self.item("nodes", n, element)[0], element) for n in listed]


def read_gltf(path: Path) -> tuple[list[FloatArray], IndexArray, IndexArray]:
    """All triangle primitives of the default scene, in world coordinates, as one
    mesh; poses = base shape, then base + each morph target."""
    import pygltflib

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gltf = pygltflib.GLTF2().load(str(path))
    except OSError as error:
        raise MeshFormatError(f"{path}: cannot read the file: {error.strerror}") from None
    except Exception as error:  # pygltflib and its JSON decoding raise many kinds
        raise MeshFormatError(f"{path}: cannot read the glTF file: {reason_of(error)}") from None
    if gltf is None:
        raise MeshFormatError(f"{path}: cannot read the glTF file (no JSON chunk)")
    document = _GltfDocument(gltf, path)
    for index, image in enumerate(document.array("images")):
        uri = getattr(image, "uri", None)
        if isinstance(uri, str) and not uri.startswith("data:"):
            gltf_resource(path, uri, f"images[{index}]")
    pieces: list[tuple[list[FloatArray], IndexArray]] = []
    vertex_base = 0
    target_count = 0
    # Depth first, children in order, without recursion (a chain of thousands of nodes
    # is valid glTF); glTF nodes form trees, so a node met twice is a cycle or a second
    # parent, refused (it would also repeat its meshes).
    stack = [(index, element, np.eye(4)) for index, element in reversed(document.roots())]
    visited: set[int] = set()
    while stack:
        node_index, reached_from, parent = stack.pop()
        where = f"nodes[{node_index}]"
        if node_index in visited:
            raise document.fail(
                f"{where} (from {reached_from}) is reached twice: the nodes form a cycle or a "
                "node has two parents, but glTF nodes must form trees"
            )
        visited.add(node_index)
        node = document.array("nodes")[node_index]
        world = parent @ document.matrix(node, where)
        mesh_index = getattr(node, "mesh", None)
        if mesh_index is not None:
            mesh_index, mesh = document.item("meshes", mesh_index, f"{where}.mesh")
            primitives = getattr(mesh, "primitives", None) or []
            if not isinstance(primitives, list):
                raise document.fail(f"meshes[{mesh_index}].primitives is not a list")
            for p, primitive in enumerate(primitives):
                element = f"meshes[{mesh_index}].primitives[{p}]"
                mode = getattr(primitive, "mode", None)
                if mode is not None and (isinstance(mode, bool) or mode not in _PRIMITIVE_MODES):
                    raise document.fail(f"{element}.mode {shown(mode)} is not 0 to 6")
                if mode not in (None, _TRIANGLES):
                    continue  # points, lines and strips are not surfaces we read
                attributes = getattr(primitive, "attributes", None)
                position = getattr(attributes, "POSITION", None)
                if position is None:
                    raise document.fail(f"{element} has no POSITION attribute")
                base = document.accessor(position, f"{element}.attributes.POSITION", kind="VEC3")
                count = len(base)
                triangles = document.triangles(primitive, element, count)
                shapes = [base]
                targets = getattr(primitive, "targets", None) or []
                if not isinstance(targets, list):
                    raise document.fail(f"{element}.targets is not a list")
                for k, target in enumerate(targets):
                    delta = (
                        target.get("POSITION")
                        if isinstance(target, dict)
                        else getattr(target, "POSITION", None)
                    )
                    if delta is None:
                        shapes.append(base.copy())
                        continue
                    shapes.append(
                        base
                        + document.accessor(
                            delta, f"{element}.targets[{k}].POSITION", kind="VEC3", count=count
                        )
                    )
                target_count = max(target_count, len(shapes) - 1)
                homogeneous = [np.c_[s, np.ones(count)] @ world.T for s in shapes]
                pieces.append(([h[:, :3] for h in homogeneous], triangles + vertex_base))
                vertex_base += count
        children = getattr(node, "children", None) or []
        if not isinstance(children, list):
            raise document.fail(f"{where}.children is not a list")
        element = f"{where}.children"
        for child in reversed(children):
            stack.append((document.item("nodes", child, element)[0], element, world))
    if not pieces:
        raise MeshFormatError(f"{path}: the glTF scene has no triangle meshes")
    poses = []
    for k in range(target_count + 1):
        # A primitive without morph targets keeps its base shape in every pose.
        pose = [shapes[k] if k < len(shapes) else shapes[0] for shapes, _ in pieces]
        poses.append(np.ascontiguousarray(np.concatenate(pose)))
    indices = np.concatenate([triangles for _, triangles in pieces])
    offsets = np.arange(len(indices) // 3 + 1, dtype=np.int64) * 3
    return poses, offsets, indices
