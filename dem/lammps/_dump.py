"""Reading the backend's LAMMPS text dump back into per-particle arrays (internal).

The dump holds, each recorded frame, one line per atom: ``id type [mol] x y z vx vy vz wx
wy wz cc`` (``dump_modify sort id``). Atoms map to particles by their IDs (initial ones,
fixed by the data file) or, for inlet-fed ones, by their order of appearance per atom type
(one type per inlet); an ID that vanishes (the backend deletes particles that left the
domain) and comes back later is a new particle (LAMMPS may reuse the largest ID).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Frame", "read_dump"]


@dataclass
class Frame:
    """One dump frame: the timestep and the atom table (columns as in the header)."""

    step: int
    columns: tuple[str, ...]
    data: np.ndarray


def read_dump(path: Path) -> list[Frame]:
    """All frames of a ``dump custom`` text file."""
    frames: list[Frame] = []
    with open(path, "r") as handle:
        lines = handle.read().split("\n")
    i, n = 0, len(lines)
    while i < n:
        if not lines[i].startswith("ITEM: TIMESTEP"):
            i += 1
            continue
        step = int(lines[i + 1])
        count = int(lines[i + 3])
        header = lines[i + 8]
        if not header.startswith("ITEM: ATOMS"):
            raise ValueError(f"{path}: unexpected dump layout at line {i + 9}: {header!r}")
        columns = tuple(header.split()[2:])
        body = lines[i + 9:i + 9 + count]
        if count:
            data = np.array(" ".join(body).split(), dtype=float).reshape(count, len(columns))
        else:
            data = np.zeros((0, len(columns)))
        frames.append(Frame(step, columns, data))
        i += 9 + count
    return frames
