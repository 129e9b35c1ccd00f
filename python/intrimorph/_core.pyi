"""Type stubs of the native engine (private: use the facade in ``intrimorph``)."""

from typing import Any

import numpy as np
import numpy.typing as npt

DEFAULT_PLANARITY_TOLERANCE: float
COORDINATE_LIMIT: float
SMALLEST_EXTENT: float

def methods() -> list[str]: ...
def metric_keys() -> list[dict[str, str]]: ...
def method_capabilities() -> list[tuple[str, dict[str, bool]]]: ...

class CoreMesh:
    @staticmethod
    def build(
        positions: npt.NDArray[np.float64],
        face_offsets: npt.NDArray[np.int64],
        face_vertices: npt.NDArray[np.int64],
    ) -> tuple[CoreMesh, bool]: ...
    def with_positions(self, positions: npt.NDArray[np.float64]) -> CoreMesh: ...
    def same_connectivity(self, other: CoreMesh) -> bool: ...
    @property
    def vertex_count(self) -> int: ...
    @property
    def face_count(self) -> int: ...
    @property
    def edge_count(self) -> int: ...
    @property
    def halfedge_count(self) -> int: ...
    @property
    def euler_characteristic(self) -> int: ...
    @property
    def volume(self) -> float: ...
    @property
    def surface_area(self) -> float: ...
    @property
    def centroid(self) -> tuple[float, float, float]: ...
    def positions(self) -> npt.NDArray[np.float64]: ...
    def face_offsets(self) -> npt.NDArray[np.int64]: ...
    def face_vertices(self) -> npt.NDArray[np.int64]: ...
    def edges(self) -> npt.NDArray[np.int64]: ...
    def edge_faces(self) -> npt.NDArray[np.int64]: ...
    def face_normals(self) -> npt.NDArray[np.float64]: ...
    def face_areas(self) -> npt.NDArray[np.float64]: ...
    def edge_lengths(self) -> npt.NDArray[np.float64]: ...
    def dihedral_angles(self) -> npt.NDArray[np.float64]: ...
    def interior_angles(self) -> npt.NDArray[np.float64]: ...
    def outface_normals(self) -> npt.NDArray[np.float64]: ...
    def face_nonplanarities(self) -> npt.NDArray[np.float64]: ...
    def self_intersections(self) -> npt.NDArray[np.int64]: ...
    def self_intersections_touching(
        self, faces: npt.NDArray[np.int64]
    ) -> npt.NDArray[np.int64]: ...
    def triangulate(
        self, split: npt.NDArray[np.bool_]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...

class CorePlan:
    def __init__(
        self,
        a: CoreMesh,
        b: CoreMesh,
        method: str,
        refine: int = 0,
        normals: str = "frames",
        volume: str = "lerp",
        sampling: str = "auto",
        contacts: bool = False,
    ) -> None: ...
    @staticmethod
    def general(
        correspondence: CoreCorrespondence,
        method: str,
        refine: int = 0,
        volume: str = "lerp",
        sampling: str = "auto",
    ) -> CorePlan: ...
    def ends(self) -> tuple[CoreMesh, CoreMesh]: ...
    @property
    def method(self) -> str: ...
    @property
    def sampled_frames(self) -> tuple[int, float] | None: ...
    def evaluate_into(
        self, t: float, out: npt.NDArray[np.float64], volume: float | None = None
    ) -> None: ...
    def evaluate_frames(
        self, ts: npt.NDArray[np.float64], volumes: npt.NDArray[np.float64] | None = None
    ) -> npt.NDArray[np.float64]: ...
    def measure(
        self,
        ts: npt.NDArray[np.float64],
        frames: npt.NDArray[np.float64],
        self_intersections: bool = False,
        closure: bool = False,
    ) -> list[dict[str, float | int | bool | None]]: ...

class CoreSequence:
    def __init__(
        self,
        keys: list[CoreMesh],
        times: list[float] | None = None,
        method: str = "intrinsic",
        refine: int = 0,
        normals: str = "frames",
        volume: str = "lerp",
        sampling: str = "auto",
    ) -> None: ...
    @property
    def method(self) -> str: ...
    @property
    def sampled_frames(self) -> tuple[int, float] | None: ...
    @property
    def key_times(self) -> list[float]: ...
    def evaluate_into(self, t: float, out: npt.NDArray[np.float64]) -> None: ...
    def evaluate_frames(self, ts: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...

class CoreCorrespondence:
    def __init__(
        self,
        vertex_count: int,
        face_offsets: npt.NDArray[np.int64],
        face_vertices: npt.NDArray[np.int64],
        to_a: list[tuple[object, ...]],
        to_b: list[tuple[object, ...]],
        a: CoreMesh,
        b: CoreMesh,
    ) -> None: ...
    def positions(self, side: str) -> npt.NDArray[np.float64]: ...
    def super_graph(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...

def search(
    a: CoreMesh,
    b: CoreMesh,
    metric: str,
    stiffness: tuple[float, float, float, float, float],
    k: int = 1,
) -> tuple[list[tuple[npt.NDArray[np.int64], float]], int, int]: ...
def simplify(
    mesh: CoreMesh, target_faces: int
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...
def sphere_embedding(
    mesh: CoreMesh, iterations: int = 0, start: str = "tutte"
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.int64],
    npt.NDArray[np.int64],
    int,
    int,
    tuple[int, float, float],
]: ...
def sphere_validity(
    points: npt.NDArray[np.float64], triangles: npt.NDArray[np.int64]
) -> tuple[int, int, float, float, float]: ...

#: What ``correspond`` and ``correspond_on_embedding`` return: the correspondence, its
#: faces' offsets and corners, each M vertex's point on A and on B, and the report.
Corresponded = tuple[
    CoreCorrespondence,
    npt.NDArray[np.int64],
    npt.NDArray[np.int64],
    list[tuple[Any, ...]],
    list[tuple[Any, ...]],
    dict[str, Any],
]

def correspond(
    a: CoreMesh,
    b: CoreMesh,
    iterations: int,
    features: list[tuple[int, int]] = ...,
    snap: float | None = None,
    preimages: tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]] | None = None,
) -> Corresponded: ...

class CoreSphereEmbedding:
    """A mesh's spherical embedding made beforehand (``embed_for_map``)."""

def embed_for_map(mesh: CoreMesh, iterations: int, side: str) -> CoreSphereEmbedding: ...
def correspond_on_embedding(
    a: CoreMesh,
    embedding: CoreSphereEmbedding,
    b: CoreMesh,
    features: list[tuple[int, int]],
    snap: float | None,
    preimages: tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]] | None = None,
    b_embedding: CoreSphereEmbedding | None = None,
) -> Corresponded: ...
def nearest_point_around(
    points: npt.NDArray[np.float64],
    triangles: npt.NDArray[np.int64],
    vertices: npt.NDArray[np.int64],
    queries: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]: ...
def nearest_in_triangles(
    points: npt.NDArray[np.float64],
    triangles: npt.NDArray[np.int64],
    queries: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def _panic_for_tests(message: str, on_worker: bool) -> None: ...
