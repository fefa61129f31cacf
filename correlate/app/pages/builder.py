"""Build page: a campaign made in the browser from raw lab files (correlate.app.builder holds the logic)."""

from __future__ import annotations

from pathlib import Path

import streamlit as st

from correlate.app import builder, state, ui, uploads
from correlate.sim.config import list_presets, read_raw

FOLDER = "build_folder"

st.title("Build a campaign")
flash = st.session_state.pop(state.FLASH, None)
if flash:
    st.success(flash)
st.caption(
    "From lab files without a manifest: pick the configuration, set the test conditions, map the "
    "channels, choose what calibration fits, then save campaign.toml. The result is an ordinary "
    "campaign folder: the command line reads the same thing."
)

# --- 1. the files ----------------------------------------------------------------------------------
open_path = st.session_state.get(state.CAMPAIGN)
open_is_upload = bool(open_path) and Path(open_path).resolve().is_relative_to(uploads.workspace_root().resolve())
sources = ["upload files here", "a folder on the server"] + (["the files of the open upload"] if open_is_upload else [])
source = st.radio("lab files", sources, horizontal=True, key="build_source")
if source == "upload files here":
    files = st.file_uploader("lab files and configuration", accept_multiple_files=True, key="build_uploads")
    if st.button("Use these files", key="build_stage", disabled=not files):
        with ui.user_errors():
            ws = state.workspace()
            n = 1 + len(list(ws.glob("build-*")))
            uploads.save_uploads([(f.name, f.getvalue()) for f in files], ws / f"build-{n}")
            st.session_state[FOLDER] = str(ws / f"build-{n}")
elif source == "a folder on the server":
    where = st.text_input("folder on the server", key="build_server_folder")
    if st.button("Use this folder", key="build_stage_folder", disabled=not where):
        with ui.user_errors():
            st.session_state[FOLDER] = str(builder.stage_folder(Path(where), state.workspace()))
elif st.button("Use the open upload's files", key="build_stage_open"):
    with ui.user_errors():
        st.session_state[FOLDER] = str(builder.stage_folder(Path(open_path), state.workspace()))

folder = Path(st.session_state[FOLDER]) if st.session_state.get(FOLDER) else None
if folder is None or not folder.is_dir():
    st.info("Choose the lab files first.")
    st.stop()
data = builder.data_files(folder)
configs = sorted(p.name for p in folder.glob("*.toml") if p.name != "campaign.toml")
st.markdown(f"**{len(data)} lab file(s)**: " + ", ".join(p.name for p in data))

# --- 2. configuration and conditions ----------------------------------------------------------------
st.subheader("Configuration and test conditions")
choices = configs + list_presets()
config = st.selectbox("configuration (an uploaded TOML or a preset)", choices, key="build_config")
raw = None
with ui.user_errors("Configuration"):
    raw, _ = read_raw(folder / config if config in configs else config)
if raw is None:
    st.stop()
keys = builder.condition_keys(raw)
defaults = builder.condition_defaults(raw)
shared = {}
cols = st.columns(3)
for col, k in zip(cols, ("mass", "ambient_pressure", "ambient_temperature")):
    label, _, unit = builder.CONDITIONS[k]
    shared[k] = col.number_input(f"{label} [{unit}]", value=defaults[k], key=f"build_{k}", format="%.6g") or None

st.markdown("**Runs**: the conditions of each test and the measured impact speed (light gate), if any.")
table = []
for p in data:
    rid = uploads.safe_name(p.stem)
    c = st.columns([1.2, 1, 1.1, 1.1, 1.1, 1, 1.2, 2])
    table.append(
        {
            "id": c[0].text_input("run id", value=rid, key=f"build_{p.name}_id"),
            "file": p.name,
            "role": c[1].selectbox("role", ["fit", "validate", "any"], key=f"build_{p.name}_role"),
            "speed": c[2].number_input(
                "speed [m/s]", value=defaults["speed"] or 0.0, key=f"build_{p.name}_speed", format="%.4g"
            ),
            "pressure": c[3].number_input(
                "pressure [Pa]", value=defaults["pressure"] or 0.0, key=f"build_{p.name}_pressure", format="%.6g"
            ),
            "impact_velocity": c[4].number_input(
                "light gate [m/s]", value=None, key=f"build_{p.name}_v", format="%.4g", help="0 or empty: none"
            ),
            "uncertainty": c[5].number_input(
                "± [m/s]", value=None, min_value=0.0, key=f"build_{p.name}_u", format="%.3g"
            ),
            "source": c[6].text_input("source", value="", key=f"build_{p.name}_source"),
            "description": c[7].text_input("description", value="", key=f"build_{p.name}_description"),
        }
    )

# --- 3. channels ------------------------------------------------------------------------------------
st.subheader("Channels")
maps: dict[str, dict[str, str]] = {}
found: list[str] = []
record_starts: list[float] = []
for p in data:
    with ui.user_errors(f"Reading {p.name}"):
        from correlate.io import read

        run = read(p)
        record_starts += [float(ch.time[0]) for ch in run if ch.n > 0]
        taken: list[str] = []
        mapping = []
        for ch in run:
            guess = builder.guess_channel(ch.name, ch.quantity, taken)
            taken.append(guess)
            mapping.append({"channel": ch.name, "quantity": ch.quantity, "canonical name": guess})
        edited = st.data_editor(mapping, key=f"build_map_{p.name}", hide_index=True, disabled=["channel", "quantity"])
        maps[p.name] = {r["channel"]: r["canonical name"] for r in edited}
        found += [r["canonical name"] for r in edited if r["canonical name"] not in found]

# --- 4. what calibration fits -------------------------------------------------------------------------
st.subheader("Calibration")
vents = [v.get("name") for v in raw.get("vents") or [] if v.get("name")]
options = [keys["speed"], keys["pressure"], keys["mass"]] + [f"config.vents.{v}.cd" for v in vents]
default_free = [o for o in options if o.endswith(".cd")] + [keys["speed"]]
free = st.multiselect("free parameters", options, default=default_free, key="build_free")
fit_channels = st.multiselect(
    "fitted channels",
    found,
    default=[c for c in found if c.startswith(("accel_", "P"))],
    key="build_channels",
)
time_zero_default = builder.default_time_zero(record_starts)
time_zero = st.selectbox(
    "time zero",
    builder.TIME_ZERO_CHOICES,
    index=builder.TIME_ZERO_CHOICES.index(time_zero_default),
    key="build_time_zero",
    help="none: the files' t = 0 is the trigger (records with a pre-trigger at negative times); "
    "threshold: contact is found from the accelerometer's rise",
)
name = st.text_input("campaign name", value=folder.name, key="build_name")


def _draft() -> builder.CampaignDraft:
    runs = []
    for r in table:
        scalars = {}
        if r["impact_velocity"]:
            scalars["impact_velocity"] = {
                "value": float(r["impact_velocity"]),
                "unit": "m/s",
                "uncertainty": r["uncertainty"],
                "source": r["source"] or None,
            }
        conditions = {"speed": r["speed"] or None, "pressure": r["pressure"] or None, **shared}
        runs.append(
            builder.RunDraft(
                id=str(r["id"]),
                file=r["file"],
                role=r["role"],
                description=r["description"],
                conditions=conditions,
                channel_map=maps.get(r["file"], {}),
                scalars=scalars,
            )
        )
    return builder.CampaignDraft(
        name=name,
        configuration=config,
        runs=runs,
        keys=keys,
        free=free,
        channels=fit_channels,
        reduction={"time_zero": time_zero},
    )


# --- 5. preview and save ----------------------------------------------------------------------------
c1, c2 = st.columns(2)
if c1.button("Preview", key="build_preview"):
    with ui.user_errors():
        draft = _draft()
        st.code(draft.toml(), language="toml")
        ids = builder.check(draft, folder)
        st.success(f"campaign.toml reads: {len(ids)} run(s), " + ", ".join(ids) + ".")
if c2.button("Save and open", key="build_save", type="primary"):
    with ui.user_errors():
        camp = builder.save(_draft(), folder)
        state.open_campaign(camp.root)
        st.session_state["built_manifest"] = camp.manifest_path.read_text()
        state.opened(f"Saved campaign.toml and opened {camp.name}.")
if st.session_state.get("built_manifest"):
    st.download_button(
        "Download campaign.toml",
        data=st.session_state["built_manifest"],
        file_name="campaign.toml",
        mime="application/toml",
        key="build_download",
    )
