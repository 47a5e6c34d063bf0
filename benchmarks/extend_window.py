"""Carry a funnel campaign's finished runs over to a longer discharge window.

A funnel run with the baffle ends at the first frame at which its funnel has drained and
its heap has settled and come to rest (``dem.DrainStop``), or at the end of its discharge
window, whichever comes first. The window enters the engine only as the run's duration (the
number of steps and of frames to allocate; the blow-up check's energy budget takes the
baffle's travel, which ends long before), so a run that the stop ended before the window
ran exactly as it would have with any longer window. Such a run is kept; a run that reached
its window (its last frame within 1.5 frame intervals of the window's end), or that did not
finish ``ok``, is removed so that a resumed campaign evaluates it again at the new window.
The campaign's recorded attrs then name the new window (``funnel_discharge_window`` and
``preset_funnel_discharge_window``), and a call with the new setup resumes in the folder.
Every campaign of a setup records the funnel's window, the drop test's too; the runs of
another rig are kept as they are.

Run: ``python benchmarks/extend_window.py FOLDER [FOLDER ...] --window 4.32 [--dry-run]``
(each FOLDER a campaign folder with a ``campaign.json``; the run files keep their own
``rig_discharge_window`` attr, the window they were simulated with).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import xarray as xr  # noqa: E402

from doe import _campaign_store as store  # noqa: E402

#: The attrs of a funnel campaign that hold its discharge window [s].
WINDOW_ATTRS = ("funnel_discharge_window", "preset_funnel_discharge_window")


def ended_before_window(ds: xr.Dataset, window: float, frame: float) -> bool:
    """Whether a funnel run file's last frame lies more than 1.5 frame intervals before the
    end of ``window`` [s] (counted from the run's t0, as its ``outflow_time`` is)."""
    if "outflow_time" not in ds.coords or ds.sizes.get("outflow_time", 0) == 0:
        return False
    return float(ds["outflow_time"].values[-1]) < window - 1.5 * frame


def extend(folder: Path, window: float, dry_run: bool = False) -> tuple[list[int], list[int]]:
    """Carry the campaign in ``folder`` over to ``window`` [s]; returns the labels of the
    runs kept and of those removed. Refuses (ValueError) a folder that is not a funnel
    campaign or whose window is not shorter than ``window``."""
    manifest = store.read_manifest(folder)
    if manifest is None:
        raise ValueError(f"{folder} holds no {store.MANIFEST}: not a campaign folder")
    attrs = manifest.get("attrs", {})
    if "funnel_discharge_window" not in attrs:
        raise ValueError(f"{folder}: its campaign records no funnel_discharge_window")
    old = float(attrs["funnel_discharge_window"])
    if not window > old:
        raise ValueError(f"{folder}: the new window {window:g} s is not longer than the "
                         f"recorded {old:g} s")
    frame = float(attrs.get("funnel_frame_interval", 0.01))
    kept, removed = [], []
    for label, path in sorted(store.run_files(folder).items()):
        ds = store.read_run(path)
        if ds is not None and ds.attrs.get("rig") != "funnel":
            ok = True  # a drop run: the funnel's window does not enter it
        else:
            ok = (ds is not None and str(ds.attrs.get("status", "")) == "ok"
                  and ended_before_window(ds, old, frame))
        (kept if ok else removed).append(label)
        if ds is not None:
            ds.close()
        if not ok and not dry_run:
            path.unlink()
    if not dry_run:
        for k in WINDOW_ATTRS:
            if k in attrs:
                attrs[k] = window
        manifest["attrs"] = attrs
        store.atomic_text(json.dumps(manifest, indent=1) + "\n", folder / store.MANIFEST)
    return kept, removed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--window", type=float, required=True, help="the new window [s]")
    ap.add_argument("--dry-run", action="store_true", help="say what would be done")
    a = ap.parse_args(argv)
    for folder in a.folders:
        try:
            kept, removed = extend(folder, a.window, a.dry_run)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        verb = "would keep" if a.dry_run else "kept"
        print(f"{folder}: {verb} runs {kept or 'none'}; "
              f"{'would remove' if a.dry_run else 'removed'} {removed or 'none'} "
              f"(to be run again at {a.window:g} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
