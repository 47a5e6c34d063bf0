"""What the rigs share: their run specification."""

from __future__ import annotations

from dem.scene import RunSpec


class RigRunSpec:
    """Mixin of the rigs: ``run_spec`` from the rig's own ``duration()``."""

    def duration(self) -> float:  # pragma: no cover - each rig defines it
        raise NotImplementedError

    def run_spec(self, *, seed: int = 0, threads: int | None = 1,
                 safe_fraction: float = 0.2, skin: float | None = None) -> RunSpec:
        """How to run the rig's scene: its duration [s], seed, threads, step fraction and
        neighbour skin [m] (see :class:`dem.RunSpec`)."""
        return RunSpec(duration=self.duration(), seed=seed, threads=threads,
                       safe_fraction=safe_fraction, skin=skin)
