"""Small helpers the library, the plugins and the ``vpec`` commands share.

They live here, not in :mod:`vpec_skills.cli`, so library code never imports the command line.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any


def jsonable(obj: Any) -> Any:
    """``json.dumps``' ``default=``: numpy arrays and scalars, dataclasses and sets as JSON
    values; anything else as its ``str``."""
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.asdict(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    return str(obj)


def progress(iterable: Any = None, **kwargs: Any) -> Any:
    """A tqdm progress bar on stderr, hidden when stderr is not a terminal or under --json."""
    from tqdm import tqdm

    kwargs.setdefault("file", sys.stderr)
    kwargs.setdefault("dynamic_ncols", True)
    kwargs.setdefault("disable", None)
    return tqdm(iterable, **kwargs)
