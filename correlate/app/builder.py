"""The campaign builder: a ``campaign.toml`` made from raw lab files, as the CLI would read it.

A user with lab files and no manifest picks a configuration (a preset or a TOML
file), sets the few values that change from run to run (payload mass, impact
speed, bag pressure, ambient pressure and temperature), maps each file's
channels to canonical names (guesses offered by :func:`guess_channel`), chooses
the free parameters and the measured scalars with their uncertainties, and
saves the manifest.  Everything here is plain data and functions (the page,
``correlate/app/pages/builder.py``, only draws widgets), and the result is an
ordinary campaign folder: ``correlate diagnose FOLDER`` reads the same thing.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..campaign import MANIFEST_NAME, Campaign
from ..errors import InputError
from ..io.atomic import atomic_write_bytes
from ..io.names import canonical

#: Canonical name offered first for a channel of each quantity (the plate-on-bag drop rig's names).
FIRST_GUESS = {
    "acceleration": "accel_plate_z",
    "velocity": "vel_plate_z",
    "displacement": "stroke",
    "pressure": "P1",
    "temperature": "Tgas1",
    "force": "F1",
}

#: Words in a lab's channel name that tell its quantity when the reader could not.
_WORDS = [
    (re.compile(r"acc|g\b", re.I), "acceleration"),
    (re.compile(r"press|\bp\d*\b|kpa|psi", re.I), "pressure"),
    (re.compile(r"temp|\bt\d+\b", re.I), "temperature"),
    (re.compile(r"force|load|\bf\d+\b", re.I), "force"),
    (re.compile(r"stroke|disp|travel|lvdt", re.I), "displacement"),
    (re.compile(r"vel|speed", re.I), "velocity"),
]

#: The values of a configuration a user changes, by what they are: (label, flat name pattern, unit).
#: ``{body}``, ``{bag}`` are the impact's body and bag names in the configuration.
CONDITIONS = {
    "speed": ("impact speed", "config.impact.speed", "m/s"),
    "pressure": ("bag pressure (absolute)", "config.bags.{bag}.pressure", "Pa"),
    "mass": ("payload mass", "config.bodies.{body}.mass", "kg"),
    "ambient_pressure": ("ambient pressure", "config.ambient.pressure", "Pa"),
    "ambient_temperature": ("ambient temperature", "config.ambient.temperature", "K"),
}


def guess_channel(name: str, quantity: str | None, taken: Sequence[str] = ()) -> str:
    """The canonical name a lab channel most likely is.

    A name that already is canonical stays; otherwise the rig's usual name for its quantity
    (from the reader, else from words in the name: "Press 1 (kPa)" is a pressure), numbered
    on when taken (``P1`` -> ``P2``).  Unknown channels keep their own name.
    """
    known = canonical(name)
    if known is not None:
        return known[0]
    if not quantity or quantity not in FIRST_GUESS:
        quantity = next((q for pat, q in _WORDS if pat.search(name)), quantity)
    guess = FIRST_GUESS.get(quantity or "")
    if guess is None:
        return name
    m = re.match(r"^([A-Za-z]+)(\d+)$", guess)
    while guess in taken and m:
        guess = f"{m.group(1)}{int(guess[len(m.group(1)) :]) + 1}"
    return guess


def configuration_names(config: Mapping[str, Any]) -> dict[str, str]:
    """The impact's body and bag names of a raw configuration (for the condition keys)."""
    impact = config.get("impact") or {}
    bags = config.get("bags") or [{}]
    bodies = config.get("bodies") or [{}]
    return {
        "body": str(impact.get("body") or bodies[0].get("name") or "payload"),
        "bag": str(impact.get("bag") or bags[0].get("name") or "bag"),
    }


def condition_keys(config: Mapping[str, Any]) -> dict[str, str]:
    """Condition -> flat configuration key (``"mass"`` -> ``config.bodies.plate.mass``)."""
    names = configuration_names(config)
    return {k: pattern.format(**names) for k, (_, pattern, _) in CONDITIONS.items()}


def condition_defaults(config: Mapping[str, Any]) -> dict[str, float | None]:
    """The configuration's own value of every condition (None when it does not set one)."""
    from ..sim.config import get_path

    out = {}
    for k, key in condition_keys(config).items():
        try:
            v = get_path(dict(config), key[len("config.") :])
        except (IndexError, ValueError):  # a list index the configuration does not have: no default
            v = None
        out[k] = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None
    return out


#: Time-zero methods the builder offers (the reduction's ``time_zero``, docs/formats.md).
TIME_ZERO_CHOICES = ("none", "threshold")


def default_time_zero(record_starts: Sequence[float]) -> str:
    """The time-zero method a campaign built from these files starts with.

    Parameters
    ----------
    record_starts : sequence of float
        Time [s] of the first sample of each file's record, on the file's own time axis.

    Returns
    -------
    str
        ``"none"`` when every record starts before 0: the recorder was triggered (by a contact
        switch or a level) and its file already puts t = 0 at the trigger, with the pre-trigger at
        negative times; detecting contact again from the accelerometer would move t = 0 by the
        detector's jitter (a fraction of a millisecond, different in the test and in the noiseless
        model), which a correlation then reads as a misfit.  ``"threshold"`` otherwise (records
        that start at the trigger or at an arbitrary time: contact is found in the data).
    """
    starts = [float(t) for t in record_starts]
    return "none" if starts and all(t < 0 for t in starts) else "threshold"


@dataclasses.dataclass
class RunDraft:
    """One run of the campaign being built.

    Attributes
    ----------
    id : str
    file : str
        The data file (or MME folder), relative to the campaign folder.
    role : str
        ``fit``, ``validate`` or ``any``.
    description : str
    conditions : dict
        Condition (``speed``, ``pressure`` ...) -> value in SI; None or absent keeps the configuration's.
    channel_map : dict
        File channel name -> canonical name.
    scalars : dict
        Name -> ``{"value", "unit", "uncertainty", "source"}`` (``impact_velocity`` from a light gate).
    """

    id: str
    file: str
    role: str = "fit"
    description: str = ""
    conditions: dict[str, float | None] = dataclasses.field(default_factory=dict)
    channel_map: dict[str, str] = dataclasses.field(default_factory=dict)
    scalars: dict[str, dict] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class CampaignDraft:
    """A campaign being built in the browser; :meth:`manifest` is its ``campaign.toml``."""

    name: str
    configuration: str
    runs: list[RunDraft]
    keys: dict[str, str]
    description: str = ""
    base: str = "core"
    free: list[str] = dataclasses.field(default_factory=list)
    channels: list[str] = dataclasses.field(default_factory=list)
    reduction: dict[str, Any] = dataclasses.field(default_factory=dict)

    def manifest(self) -> dict:
        """The manifest as a dict (the layout of docs/formats.md, "The campaign manifest")."""
        if not self.runs:
            raise InputError("the campaign has no run", field="runs", expected="at least one data file")
        ids = [r.id for r in self.runs]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise InputError("two runs have the same id: " + ", ".join(dup), field="run.id", expected="distinct ids")
        model: dict[str, Any] = {"base": self.base, "free": list(self.free)}
        if self.channels:
            model["channels"] = list(self.channels)
        runs = []
        for r in self.runs:
            run: dict[str, Any] = {"id": r.id, "configuration": self.configuration, "files": [r.file], "role": r.role}
            if r.description:
                run["description"] = r.description
            over = {self.keys[k]: float(v) for k, v in r.conditions.items() if v is not None and k in self.keys}
            if over:
                run["overrides"] = over
            cmap = {k: v for k, v in r.channel_map.items() if v and v != k}
            if cmap:
                run["channel_map"] = cmap
            scalars = {
                k: {kk: vv for kk, vv in s.items() if vv not in (None, "")}
                for k, s in r.scalars.items()
                if s.get("value") is not None
            }
            if scalars:
                run["scalars"] = scalars
            runs.append(run)
        out: dict[str, Any] = {"campaign": {"name": self.name}}
        if self.description:
            out["campaign"]["description"] = self.description
        if self.reduction:
            out["reduction"] = dict(self.reduction)
        out["model"] = model
        out["run"] = runs
        return out

    def toml(self) -> str:
        import tomli_w

        return tomli_w.dumps(self.manifest())


def check(draft: CampaignDraft, folder: Path) -> list[str]:
    """Validate a draft against the files in ``folder`` without writing anything there.

    The manifest is written to a scratch folder beside the data (the data hard-linked, so nothing
    is copied, and the campaign's rule that its files lie inside its folder holds), loaded and every
    run read, as :func:`save` will; a mistake raises the manifest's own user error.  Returns the run
    ids read.
    """
    import os
    import shutil
    import tempfile

    def link(src, dst):
        try:
            os.link(src, dst)
        except OSError:  # another file system: copy
            shutil.copy2(src, dst)

    folder = Path(folder)
    with tempfile.TemporaryDirectory(dir=folder.parent) as tmp:
        scratch = Path(tmp)
        for p in folder.iterdir():
            if p.name != MANIFEST_NAME and not p.name.startswith("."):
                if p.is_dir():
                    shutil.copytree(p, scratch / p.name, copy_function=link)
                else:
                    link(p, scratch / p.name)
        (scratch / MANIFEST_NAME).write_text(draft.toml())
        return [r.id for r in Campaign.load(scratch).measured_runs()]


def save(draft: CampaignDraft, folder: Path) -> Campaign:
    """Check the draft (:func:`check`), then write ``folder/campaign.toml`` atomically and load it."""
    check(draft, folder)
    atomic_write_bytes(Path(folder) / MANIFEST_NAME, draft.toml().encode("utf-8"))
    return Campaign.load(folder)


def data_files(folder: Path) -> list[Path]:
    """The lab files of a folder (an MME test folder counts as one), configurations left out."""
    out = []
    for p in sorted(Path(folder).iterdir()):
        if p.name.startswith(".") or p.name == MANIFEST_NAME or p.suffix.lower() == ".toml":
            continue
        if p.is_file() or p.is_dir():
            out.append(p)
    return out


def stage_folder(source: Path, workspace: Path) -> Path:
    """Copy the lab and configuration files of a folder on the server into a new folder of the
    workspace (the user's folder is never written to)."""
    import shutil

    source = Path(source).expanduser()
    if not source.is_dir():
        raise InputError(
            "no such folder on the server", source=source.name or str(source), expected="a folder of lab files"
        )
    n = 1 + len(list(Path(workspace).glob("build-*")))
    dest = Path(workspace) / f"build-{n}"
    dest.mkdir(parents=True)
    for p in source.iterdir():
        if p.name.startswith(".") or p.name == MANIFEST_NAME:
            continue
        (shutil.copytree if p.is_dir() else shutil.copy2)(p, dest / p.name)
    if not data_files(dest):
        shutil.rmtree(dest, ignore_errors=True)
        raise InputError(
            "the folder holds no lab file", source=source.name, expected="CSV, HDF5, MME, TDMS or MDF4 files"
        )
    return dest
