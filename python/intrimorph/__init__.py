"""intrimorph: morph closed genus-zero polyhedral meshes by interpolating intrinsic shape
parameters (dihedral angles, outface angles, edge lengths, interior angles) instead of
vertex positions.

Quick start::

    import intrimorph as im
    a, b = im.load("rest.obj"), im.load("pose.obj")
    morph = im.Morph(a, b, method="linear")
    frames = morph.frames(im.frame_times(11))     # (11, V, 3) float64
    im.write_morph(morph, "out", frames=11)         # OBJ frames, morph.glb, metrics.json
    poses = im.Sequence([a, b, im.load("pose2.obj")])  # through every key, C¹
    frames = poses.frames(21)                       # (21, V, 3): keys at frames 0, 10, 20
"""

from __future__ import annotations

from ._version import __version__ as __version__
from .batching import BatchSummary, Job, batch, read_manifest
from .correspondence import Correspondence, MatchResult, match, mesh_hash, simplify
from .errors import (
    ConnectivityMismatchError,
    ConvergenceWarning,
    CoordinateRangeError,
    CorrespondenceError,
    EmbeddingError,
    InternalError,
    IntrimorphError,
    IntrimorphWarning,
    InvalidMeshError,
    MeshFormatError,
    MethodNotApplicableError,
    MethodSkippedWarning,
    NonPlanarWarning,
    OrientationWarning,
    TriangulationWarning,
    VideoError,
    ViewerNotBuiltError,
)
from .examples import EXAMPLES, Example, load_example
from .export import write_glb, write_metrics, write_morph
from .io import load, load_poses, save
from .mesh import COORDINATE_LIMIT, PLANARITY_TOLERANCE, SMALLEST_EXTENT, Mesh
from .morph import DEFAULT_METHOD, METHODS, Morph, frame_times, morph
from .sequence import SEQUENCE_METHODS, Sequence
from .spherical import CommonMesh, SphereEmbedding, correspond, embed_on_sphere, sphere_validity
from .viewer import write_video, write_viewer

__all__ = [
    "BatchSummary",
    "Job",
    "batch",
    "read_manifest",
    "DEFAULT_METHOD",
    "EXAMPLES",
    "METHODS",
    "COORDINATE_LIMIT",
    "PLANARITY_TOLERANCE",
    "SMALLEST_EXTENT",
    "ConnectivityMismatchError",
    "Correspondence",
    "MatchResult",
    "ConvergenceWarning",
    "CoordinateRangeError",
    "CorrespondenceError",
    "EmbeddingError",
    "CommonMesh",
    "correspond",
    "Example",
    "InternalError",
    "IntrimorphError",
    "IntrimorphWarning",
    "InvalidMeshError",
    "Mesh",
    "MeshFormatError",
    "MethodNotApplicableError",
    "MethodSkippedWarning",
    "Morph",
    "SEQUENCE_METHODS",
    "Sequence",
    "NonPlanarWarning",
    "OrientationWarning",
    "TriangulationWarning",
    "VideoError",
    "ViewerNotBuiltError",
    "frame_times",
    "load",
    "load_example",
    "load_poses",
    "match",
    "mesh_hash",
    "morph",
    "save",
    "simplify",
    "SphereEmbedding",
    "embed_on_sphere",
    "sphere_validity",
    "write_glb",
    "write_metrics",
    "write_morph",
    "write_video",
    "write_viewer",
]
