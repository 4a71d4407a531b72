# Type stubs of sddpg_loihi, one section per binding file (python/*.pyi,
# joined by the build). numpy arrays in, numpy arrays and dicts out.
import os
from typing import Any, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

PathLike = Union[str, os.PathLike[str]]
# A checkpoint: a path, a (weights.p, bias.p) pair, or numpy (W, b) arrays.
Checkpoint = Union[
    PathLike,
    tuple[PathLike, PathLike],
    Sequence[npt.ArrayLike],
    Sequence[tuple[npt.ArrayLike, npt.ArrayLike]],
]
