"""Type stubs of modlat.distributed."""

import os
from typing import Any, Iterable, Mapping, Optional, Tuple, Union

import numpy.typing as npt

from . import Collection

Mesh = Union[str, os.PathLike[str], Tuple[str, npt.ArrayLike, npt.ArrayLike]]

def build_member(
    collection_state: Tuple[str, str], mesh: Mesh, k: int = 200, storage: Optional[Union[str, os.PathLike[str]]] = None
) -> Tuple[str, str, Any]: ...
def build_collection_serial(
    meshes: Iterable[Mesh],
    dir: Union[str, os.PathLike[str]],
    spec: str,
    k: int = 200,
    method: Union[Mapping[str, Any], str, None] = None,
) -> Collection: ...
def build_collection(
    client: Any,
    meshes: Iterable[Mesh],
    dir: Union[str, os.PathLike[str]],
    spec: str,
    k: int = 200,
    method: Union[Mapping[str, Any], str, None] = None,
    storage: Optional[Union[str, os.PathLike[str]]] = None,
) -> Collection: ...
