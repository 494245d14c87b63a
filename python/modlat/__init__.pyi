"""Type stubs of the modlat package (see modlat/__init__.py for the docs)."""

import os
from typing import Any, Callable, Literal, Mapping, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

Progress = Callable[[str, int, Optional[int], str], Any]
"""``progress(task, done, total, detail)``."""
PathLike = Union[str, os.PathLike[str]]
Method = Union[Mapping[str, Any], str, None]
"""Method options: ``{"module": {...}, "solve": {...}, "transport": {...}}`` or its JSON."""
F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

class ModlatError(ValueError):
    """An error of the Rust core, with its message and causes."""

class NumericalError(ModlatError):
    """A numerical failure: valid input, but a decomposition or iterative solver failed at run time."""

def read_mesh(path: PathLike) -> Tuple[F64, I64]: ...
def write_mesh(path: PathLike, V: npt.ArrayLike, F: npt.ArrayLike, scalars: Optional[npt.ArrayLike] = None) -> None: ...
def spectrum(
    V: npt.ArrayLike,
    F: npt.ArrayLike,
    k: int,
    mass: str = "barycentric",
    tol: Optional[float] = None,
    progress: Optional[Progress] = None,
) -> Tuple[F64, F64, F64]: ...
def resolve_spec(V: npt.ArrayLike, F: npt.ArrayLike, spec: str, k: int = 200) -> str: ...
def descriptors(
    V: npt.ArrayLike,
    F: npt.ArrayLike,
    spec: str,
    k: int = 200,
    mass: str = "barycentric",
    normalize: bool = False,
    progress: Optional[Progress] = None,
) -> Tuple[F64, list[str]]: ...

class ShapeModule:
    name: str
    spec: str
    columns: list[str]
    n_vertices: int
    n_descriptors: int
    rank: int
    cond: float
    projection_loss: F64
    @classmethod
    def from_mesh(
        cls,
        V: npt.ArrayLike,
        F: npt.ArrayLike,
        spec: str,
        k: int = 200,
        name: str = "shape",
        method: Method = None,
        progress: Optional[Progress] = None,
    ) -> "ShapeModule": ...
    @classmethod
    def from_descriptors(
        cls,
        D: npt.ArrayLike,
        key: str = "samples",
        names: Optional[Sequence[str]] = None,
        name: str = "shape",
        method: Method = None,
        normalize: bool = True,
    ) -> "ShapeModule": ...
    @classmethod
    def load(cls, path: PathLike) -> "ShapeModule": ...
    @classmethod
    def from_bytes(cls, data: bytes) -> "ShapeModule": ...
    def save(self, path: PathLike) -> None: ...
    def to_bytes(self) -> bytes: ...

def transfer(
    src: ShapeModule,
    dst: ShapeModule,
    functions: npt.ArrayLike,
    method: Method = None,
    efficient: bool = False,
    progress: Optional[Progress] = None,
) -> F64: ...

class Collection:
    members: list[dict[str, Any]]
    names: list[str]
    spec: str
    dir: str
    manifest: str
    @classmethod
    def create(cls, dir: PathLike, spec: str, method: Method = None) -> "Collection": ...
    @classmethod
    def open(cls, dir: PathLike) -> "Collection": ...
    def refresh(self) -> "Collection": ...
    def build_module(
        self,
        V: npt.ArrayLike,
        F: npt.ArrayLike,
        name: str,
        k: int = 200,
        progress: Optional[Progress] = None,
        replace: bool = False,
    ) -> ShapeModule: ...
    def add(self, module: ShapeModule, source: str = "", replace: bool = False) -> bool: ...
    def add_mesh(
        self,
        V: npt.ArrayLike,
        F: npt.ArrayLike,
        name: str,
        source: str = "",
        k: int = 200,
        progress: Optional[Progress] = None,
        replace: bool = False,
    ) -> ShapeModule: ...
    def add_with_basis(
        self,
        V: npt.ArrayLike,
        F: npt.ArrayLike,
        name: str,
        source: str = "",
        k: int = 200,
        progress: Optional[Progress] = None,
        replace: bool = False,
    ) -> dict[str, Any]: ...
    def sync(self) -> dict[str, Any]: ...
    def point_map(self, src: str, dst: str) -> tuple[npt.NDArray[np.int64], dict[str, Any]]: ...
    def transfer(self, src: str, dst: str, functions: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def check(self) -> dict[str, Any]: ...
    def repair(self) -> dict[str, Any]: ...
    def module(self, name: str) -> ShapeModule: ...
    def __len__(self) -> int: ...

@overload
def point_map(
    V1: npt.ArrayLike,
    F1: npt.ArrayLike,
    V2: npt.ArrayLike,
    F2: npt.ArrayLike,
    method: str = "shells",
    k: int = 50,
    k_max: int = 100,
    step: int = 5,
    with_confidence: Literal[False] = False,
) -> I64: ...
@overload
def point_map(
    V1: npt.ArrayLike,
    F1: npt.ArrayLike,
    V2: npt.ArrayLike,
    F2: npt.ArrayLike,
    method: str = "shells",
    k: int = 50,
    k_max: int = 100,
    step: int = 5,
    *,
    with_confidence: Literal[True],
) -> tuple[I64, dict[str, float]]: ...
def zoomout(
    V1: npt.ArrayLike,
    F1: npt.ArrayLike,
    V2: npt.ArrayLike,
    F2: npt.ArrayLike,
    initial: npt.ArrayLike,
    k_start: int = 20,
    k_end: int = 100,
    step: int = 5,
) -> I64: ...
def nearest_point_map(source: npt.ArrayLike, target: npt.ArrayLike) -> I64: ...
def transfer_segmentation(
    V1: npt.ArrayLike,
    F1: npt.ArrayLike,
    V2: npt.ArrayLike,
    F2: npt.ArrayLike,
    face_labels: npt.ArrayLike,
    method: Optional[str] = None,
    post: Optional[str] = None,
    train: str = "hks:50,wks:50,curv:50",
    fmap_k: int = 20,
    zoomout_to: int = 60,
    k: int = 200,
    options: Method = None,
    progress: Optional[Progress] = None,
) -> Tuple[I64, I64]: ...
