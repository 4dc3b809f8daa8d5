"""Generate the synthetic rig recording ``datasets/rig/`` (SYNTHETIC: simulated, not measured).

The pump model (``calibrate simulate``'s) at cyclic steady state, the paper's baseline condition at a
custom speed of 612 rpm (charge pressure 2.71 MPa, mean load pressure 2.775 MPa; the simulator solves
the VO's ``(Cd A)_vo``), with Table 1's parameters except **hidden seat values**: delivery seat
2.2e6 N/m and 700 N s/m, inlet seat 7e8 N/m and 8e3 N s/m. The model runs at 50 kHz; the DAQ keeps
every fifth sample, 0.9 s at 10 kHz (9000 samples, 9.2 revolutions), starting 40.34 ms after a top
dead centre (crank angle 148 degrees), so eight whole revolutions lie between the first and the last
TDC. Seed 20261216; the same seed gives the same bytes.

What the rig writes is raw: every channel in volts, through a 16-bit ADC over +-10 V (codes
0-65535, steps of 0.305 mV; the top code, +9.99969 V, is the rail), with these artefacts (their
sample indices are in ``truth.toml``):

- pressure transducers (cylinder, load, tank): 0-10 V for 0-100 bar gauge (bar gauge = 10 V;
  absolute = gauge + 1.01325 bar), 3 kPa noise;
- LVDT: 0.8 V/mm, 1 um noise, its zero 4.87 mm of piston travel after top dead centre (it reads
  -4.87 mm at TDC);
- LTS (inlet ``LTS1``, delivery ``LTS2``): the voltage of the exact relation of Eqs. 36-40 (Table 4
  geometry, ``datasets/lts_geometry.toml``, nominal) plus a seated reference voltage (the reading at
  zero lift), 3 um noise; delivered 120 us late (the controller's filter, modelled as a pure delay);
- disc wobble: while a disc is open, the measured position oscillates at 800 Hz with 0.1 mm
  amplitude (the paper's section 4), ramped in over the first 0.1 mm of lift;
- laser dropouts: four stretches of 2-4 ms where a bubble crosses the beam and the LTS sits at the
  rail, on each valve one while the disc is seated and one while it is open;
- EMI: ten isolated single-sample spikes of 20-60 bar on the cylinder pressure;
- a DAQ buffer overrun: 5 ms where every channel is NaN (the waveform timing carries on);
- the flow bench: ``generate_cd_runs.py``'s runs (seed 20261216) as a German lab's workbook, with one
  row entered twice.

Files: ``rig_run.tdms`` (LabVIEW TDMS, groups ``DAQ`` and ``Laser``), ``rig_run.csv`` (the same
samples as the lab's CSV export), the channel maps ``rig_map_tdms.toml`` and ``rig_map_csv.toml``,
``flow_bench.xlsx`` and ``truth.toml`` (the generating values). Run as a script: its folder is then on
``sys.path``, from which the sibling generators are imported.

    python datasets/generate_rig_recording.py [--out-dir datasets/rig] [--seed 20261216]
"""

from __future__ import annotations

import argparse
import io
import math
import re
import zipfile
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd
from generate_cd_runs import generate as cd_runs_csv
from generate_lts_traces import PISTON_NOISE, POSITION_NOISE, PRESSURE_NOISE
from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

from checkvalve.estimation.lts_positions import load_lts_manifolds
from checkvalve.estimation.optics import lts_voltages
from checkvalve.io.output import write_files
from checkvalve.parameters import load_condition, load_parameters, to_toml, with_values
from checkvalve.simulation import PumpSimulator

SEED = 20261216
GENERATOR = "datasets/generate_rig_recording.py"
RIG = "HP-2 check-valve rig"
RECORDED = datetime(2026, 12, 16, 10, 32, 5)  # the recording's (fictitious) start, also the files' dates

CONDITION = "baseline"
SPEED = "612 rpm"
SEATS = {  # the hidden values (Table 1: delivery 1.5e6 N/m, 1e3 N s/m; inlet 1e9 N/m, 1e4 N s/m)
    "valve.delivery.k_seat": 2.2e6,
    "valve.delivery.c_seat": 700.0,
    "valve.inlet.k_seat": 7e8,
    "valve.inlet.c_seat": 8e3,
}

SAMPLE_RATE = 10e3  # Hz, the DAQ's
OVERSAMPLE = 5  # the model runs at 50 kHz: the start and the LTS delay are on its 20 us grid
DURATION = 0.9  # s
START_TIME = 40.34e-3  # s after a top dead centre

ADC_LOW, ADC_HIGH, ADC_BITS = -10.0, 10.0, 16
ADC_STEP = (ADC_HIGH - ADC_LOW) / 2**ADC_BITS
ADC_RAIL = ADC_LOW + (2**ADC_BITS - 1) * ADC_STEP  # the top code, +9.99969 V

PRESSURE_GAIN = 10.0  # bar gauge per V
LVDT_SENSITIVITY = 0.8  # V/mm
LVDT_ZERO = 4.87e-3  # m of piston travel from TDC at which the LVDT reads 0 V
LTS_REFERENCE = {"inlet": -0.6874, "delivery": 1.9325}  # V, the LTS reading at zero lift
LTS_DELAY = 120e-6  # s
WOBBLE_AMPLITUDE = 0.1e-3  # m
WOBBLE_FREQUENCY = 800.0  # Hz
WOBBLE_RAMP = 0.1e-3  # m of lift over which the wobble grows to its full amplitude

#: (valve, disc state, search from sample, length in samples): each dropout goes to the first stretch
#: at or after that sample where the disc stays in that state from 0.5 ms before to 0.5 ms after it
DROPOUTS = (
    ("delivery", "seated", 1500, 30),
    ("delivery", "open", 3500, 40),
    ("inlet", "seated", 6500, 25),
    ("inlet", "open", 7600, 20),
)
DROPOUT_MARGIN = 5  # samples
OVERRUN = (5200, 50)  # first sample, samples
EMI_SPIKES = 10
EMI_BAR = (20.0, 60.0)  # spike size range, either sign
EMI_SPACING = 7  # samples between candidate spike positions (keeps the spikes isolated)
DUPLICATED_ROW = 17  # the flow-bench data row entered twice (0-based)
CSV_DECIMALS = {"time": 4, "volts": 6}

CHANNEL_MAP_NOTE = "value = gain * raw + offset, in unit; see datasets/README.md (rig recording)"


@dataclass(frozen=True)
class Channel:
    """One recorded channel: where the files keep it and how the channel maps read it.

    Parameters
    ----------
    group, name : str
        The TDMS group and channel.
    header : str
        The CSV header cell.
    description : str
        The TDMS ``description`` property.
    conversion : dict
        The channel map's fields besides ``source`` (``gain``, ``offset``, ``unit``, ``delay``,
        ``range``).
    """

    group: str
    name: str
    header: str
    description: str
    conversion: dict = field(default_factory=dict)


def _pressure(name: str, header: str, what: str, p_atm_bar: float) -> Channel:
    conversion = {"gain": PRESSURE_GAIN, "offset": p_atm_bar, "unit": "bar"}
    return Channel("DAQ", name, header, f"{what} pressure transducer, 0-10 V = 0-100 bar gauge", conversion)


def _lts(valve: str, name: str, header: str) -> Channel:
    conversion = {
        "offset": -LTS_REFERENCE[valve],
        "unit": "V",
        "delay": f"{LTS_DELAY * 1e6:g} us",
        "range": [ADC_LOW, math.floor(ADC_RAIL * 1e5) / 1e5],
    }
    description = f"{valve} valve laser triangulation sensor, absolute output (seated reference included)"
    return Channel("Laser", name, header, description, conversion)


def channels(p_atm: float) -> dict[str, Channel]:
    """The recorded channels by their trace-format name.

    Parameters
    ----------
    p_atm : float
        Atmospheric pressure [Pa], the gauge transducers' reference.

    Returns
    -------
    dict of str to Channel
    """
    bar = p_atm / 1e5
    lvdt = {"gain": 1.0 / LVDT_SENSITIVITY, "unit": "mm"}
    return {
        "cylinder_pressure": _pressure("PT_cyl", "p_Zyl (V)", "cylinder", bar),
        "load_pressure": _pressure("PT_load", "p_Last (V)", "load", bar),
        "tank_pressure": _pressure("PT_tank", "p_Tank (V)", "tank", bar),
        "piston_position": Channel("DAQ", "LVDT", "LVDT (V)", "piston LVDT, 0.8 V/mm, zero not at TDC", lvdt),
        "inlet_lts_voltage": _lts("inlet", "LTS1", "LTS_Ein (V)"),
        "delivery_lts_voltage": _lts("delivery", "LTS2", "LTS_Aus (V)"),
    }


@dataclass(frozen=True)
class Recording:
    """The raw samples (volts, NaN in the overrun) and the values that generated them.

    Parameters
    ----------
    raw : dict of str to ndarray
        Each channel's samples by trace-format name, in volts.
    channels : dict of str to Channel
        Where each channel goes in the files.
    truth : dict
        The contents of ``truth.toml`` (see :func:`_toml_text` for the layout).
    """

    raw: dict[str, np.ndarray]
    channels: dict[str, Channel]
    truth: dict

    @property
    def samples(self) -> int:
        return int(next(iter(self.raw.values())).size)


def adc(volts: np.ndarray) -> np.ndarray:
    """A 16-bit ADC over +-10 V: the nearest of the codes 0-65535 (clipped), as volts.

    Parameters
    ----------
    volts : ndarray

    Returns
    -------
    ndarray
        The quantised voltages; out of range inputs read as the end codes.
    """
    codes = np.clip(np.round((np.asarray(volts) - ADC_LOW) / ADC_STEP), 0, 2**ADC_BITS - 1)
    return ADC_LOW + codes * ADC_STEP


def stretch(mask: np.ndarray, start: int, length: int, margin: int = DROPOUT_MARGIN) -> int:
    """First sample ``i >= start`` with ``mask`` true from ``i - margin`` to ``i + length + margin``.

    Parameters
    ----------
    mask : ndarray of bool
    start, length, margin : int

    Returns
    -------
    int
        The stretch's first sample.

    Raises
    ------
    ValueError
        If the mask holds no such stretch after ``start``.
    """
    width = length + 2 * margin
    ok = np.convolve(mask.astype(int), np.ones(width, dtype=int), "valid") == width  # ok[j]: mask[j:j+width]
    found = np.nonzero(ok[max(start - margin, 0) :])[0]
    if not found.size:
        raise ValueError(f"no stretch of {length} samples after sample {start}")
    return int(found[0]) + max(start - margin, 0) + margin


def record(seed: int = SEED) -> Recording:
    """Simulate the pump and pass it through the rig's sensors and DAQ (see the module docstring).

    Parameters
    ----------
    seed : int
        The seed of the noise, the EMI spikes and the wobble phases.

    Returns
    -------
    Recording
    """
    pset = with_values(load_parameters(), SEATS, f"{GENERATOR} (hidden seat values)")
    cond = load_condition(CONDITION, sets=[f"condition.speed={SPEED}"])
    sim = PumpSimulator(pset)
    ss = sim.steady_state(cond)
    fine_rate = SAMPLE_RATE * OVERSAMPLE
    revolutions = math.ceil((START_TIME + DURATION) / cond.period)
    fine = sim.traces(cond, ss.periodic.z0, revolutions, vo_area=ss.periodic.vo_area, sample_rate=fine_rate).channels
    n = round(DURATION * SAMPLE_RATE)
    daq = round(START_TIME * fine_rate) + OVERSAMPLE * np.arange(n)  # the model samples the DAQ keeps
    overrun = np.zeros(n, dtype=bool)
    overrun[OVERRUN[0] : OVERRUN[0] + OVERRUN[1]] = True
    rng = np.random.default_rng(seed)
    chans = channels(pset.fluid.P_atm)
    raw, emi = _daq_volts(fine, daq, overrun, rng, pset.fluid.P_atm)
    lts_raw, phases, dropouts = _lts_volts(fine, daq - round(LTS_DELAY * fine_rate), overrun, rng)
    raw = {name: adc(v) for name, v in (raw | lts_raw).items()}
    for v in raw.values():
        v[overrun] = np.nan

    theta0 = float(fine["crank_angle"][daq[0]])
    turns = np.arange(1, int((theta0 + cond.speed * (n - 1) / SAMPLE_RATE) // (2 * math.pi)) + 1)
    tdc = (2 * math.pi * turns - theta0) / cond.speed
    dropouts = [{"channel": _where(chans[f"{d['valve']}_lts_voltage"]), **d} for d in dropouts]
    truth = {
        "synthetic": "SYNTHETIC (not measured): the pump model at cyclic steady state through a rig sensor model",
        "generator": GENERATOR,
        "seed": seed,
        "recording": {
            "sample_rate": (SAMPLE_RATE, "Hz"),
            "samples": n,
            "duration": (DURATION, "s"),
            "start_after_tdc": (START_TIME, "s"),
            "crank_angle_at_start": (theta0, "rad"),
            "tdc_times": ([float(f"{t:.6f}") for t in tdc], "s"),
            "tdc_samples_after": [math.ceil(t * SAMPLE_RATE) for t in tdc],
            "simulation_rate": (fine_rate, "Hz"),
        },
        "condition": {
            "name": CONDITION,
            "speed": (cond.speed_rpm, "rpm"),
            "charge_pressure": (cond.charge_pressure, "Pa"),
            "load_pressure_mean": (cond.load_pressure_mean, "Pa"),
            "vo_area": (ss.periodic.vo_area, "m^2"),
        },
        "seats": {
            valve: {
                "k_seat": (SEATS[f"valve.{valve}.k_seat"], "N/m"),
                "c_seat": (SEATS[f"valve.{valve}.c_seat"], "N*s/m"),
            }
            for valve in ("delivery", "inlet")
        },
        "sensors": _sensor_truth(chans, pset.fluid.P_atm),
        "artefacts": {
            "emi": {"channel": _where(chans["cylinder_pressure"]), **emi},
            "overrun": {"channels": "all", **_span(*OVERRUN)},
            "wobble": {
                "amplitude": (WOBBLE_AMPLITUDE, "m"),
                "frequency": (WOBBLE_FREQUENCY, "Hz"),
                "ramp": (WOBBLE_RAMP, "m"),
                "law": "amplitude * clip(lift / ramp, 0, 1) * sin(2 pi frequency t + phase), t the model time",
                "phase": {valve: (phase, "rad") for valve, phase in phases.items()},
            },
            "dropouts": dropouts,
        },
        "flow_bench": {
            "file": "flow_bench.xlsx",
            "generator": "datasets/generate_cd_runs.py (its generate(), with this seed)",
            "sheet": "Messungen",
            "duplicated_row": DUPLICATED_ROW,
            "duplicated_excel_rows": [DUPLICATED_ROW + 2, DUPLICATED_ROW + 3],
        },
        "simulation": {"parameter_set": to_toml(pset)},
    }
    return Recording(raw, chans, truth)


def _daq_volts(fine: dict, daq: np.ndarray, overrun: np.ndarray, rng, p_atm: float) -> tuple[dict, dict]:
    """The pressure transducers' and the LVDT's output before the ADC, with the EMI spikes.

    Parameters
    ----------
    fine : dict of str to ndarray
        The model's channels at the simulation rate.
    daq : ndarray of int
        The model samples the DAQ keeps.
    overrun : ndarray of bool
        The samples lost to the buffer overrun (no spike goes there).
    rng : numpy.random.Generator
    p_atm : float
        The gauge reference [Pa].

    Returns
    -------
    volts : dict of str to ndarray
    emi : dict
        The spikes' samples and sizes, for ``truth.toml``.
    """
    n = daq.size
    volts = {}
    for name in ("cylinder_pressure", "load_pressure", "tank_pressure"):
        pa = fine[name][daq] + rng.normal(0.0, PRESSURE_NOISE, n)
        volts[name] = (pa - p_atm) / 1e5 / PRESSURE_GAIN
    candidates = np.arange(EMI_SPACING, n - EMI_SPACING, EMI_SPACING)
    at = np.sort(rng.choice(candidates[~overrun[candidates]], EMI_SPIKES, replace=False))
    bar = rng.uniform(*EMI_BAR, EMI_SPIKES) * rng.choice([-1.0, 1.0], EMI_SPIKES)
    volts["cylinder_pressure"][at] += bar / PRESSURE_GAIN
    piston = fine["piston_position"][daq] + rng.normal(0.0, PISTON_NOISE, n)
    volts["piston_position"] = (piston - LVDT_ZERO) * 1e3 * LVDT_SENSITIVITY
    return volts, {"samples": at.tolist(), "amplitude": ([float(f"{b:.4f}") for b in bar], "bar")}


def _lts_volts(fine: dict, lts: np.ndarray, overrun: np.ndarray, rng) -> tuple[dict, dict, list]:
    """The LTS outputs before the ADC: wobble, noise, the seated references and the dropouts.

    Parameters
    ----------
    fine : dict of str to ndarray
        The model's channels at the simulation rate.
    lts : ndarray of int
        The model samples the LTS shows at the DAQ's samples (120 us earlier).
    overrun : ndarray of bool
        The samples lost to the buffer overrun (no dropout goes there).
    rng : numpy.random.Generator

    Returns
    -------
    volts : dict of str to ndarray
        A dropout reads +inf, which the ADC turns into the rail.
    phases : dict of str to float
        The wobble's phase per valve [rad].
    dropouts : list of dict
        Each dropout's valve, disc state and samples, for ``truth.toml``.
    """
    manifolds = load_lts_manifolds(Path(__file__).with_name("lts_geometry.toml"))
    volts, phases, dropouts = {}, {}, []
    for valve in ("inlet", "delivery"):
        x = fine[f"{valve}_position"][lts]
        phases[valve] = float(rng.uniform(0.0, 2 * math.pi))
        envelope = np.clip(x / WOBBLE_RAMP, 0.0, 1.0)
        wobble = (
            WOBBLE_AMPLITUDE * envelope * np.sin(2 * math.pi * WOBBLE_FREQUENCY * fine["time"][lts] + phases[valve])
        )
        measured = x + wobble + rng.normal(0.0, POSITION_NOISE, x.size)
        v = LTS_REFERENCE[valve] + lts_voltages(measured, **manifolds[valve].nominal())
        states = {"seated": x <= 0.0, "open": x > WOBBLE_RAMP}
        for which, state, start, length in DROPOUTS:
            if which == valve:
                first = stretch(states[state] & ~overrun, start, length)
                v[first : first + length] = np.inf
                dropouts.append({"valve": valve, "state": state, **_span(first, length)})
        volts[f"{valve}_lts_voltage"] = v
    return volts, phases, dropouts


def _span(first: int, length: int) -> dict:
    """A stretch of samples for ``truth.toml``: first and last sample (inclusive), start time, duration."""
    return {
        "first_sample": first,
        "last_sample": first + length - 1,
        "start_time": (first / SAMPLE_RATE, "s"),
        "duration": (length / SAMPLE_RATE, "s"),
    }


def _where(ch: Channel) -> str:
    """Where a channel is in the TDMS file and in the CSV export."""
    return f"{ch.group}/{ch.name} = CSV {ch.header!r}"


def _sensor_truth(chans: dict[str, Channel], p_atm: float) -> dict:
    """The ``[sensors]`` tables of ``truth.toml``: the ADC, the transducers, the LVDT and the LTS."""
    return {
        "adc": {
            "range": ([ADC_LOW, ADC_HIGH], "V"),
            "bits": ADC_BITS,
            "step": (ADC_STEP, "V"),
            "rail": (ADC_RAIL, "V"),
            "note": "codes 0-65535; the laser dropouts read the top code (the rail)",
        },
        "pressure": {
            "channels": [_where(chans[p]) for p in ("cylinder_pressure", "load_pressure", "tank_pressure")],
            "gain": (PRESSURE_GAIN, "bar/V"),
            "gauge_reference": (p_atm, "Pa"),
            "noise": (PRESSURE_NOISE, "Pa"),
        },
        "lvdt": {
            "channel": _where(chans["piston_position"]),
            "sensitivity": (LVDT_SENSITIVITY, "V/mm"),
            "zero": (LVDT_ZERO, "m"),
            "reading_at_tdc": (-LVDT_ZERO, "m"),
            "noise": (PISTON_NOISE, "m"),
        },
        "lts": {
            "delay": (LTS_DELAY, "s"),
            "filter": "pure delay (no low-pass)",
            "noise": (POSITION_NOISE, "m"),
            "geometry": "datasets/lts_geometry.toml (paper Table 4), nominal values",
            **{
                valve: {"channel": _where(chans[f"{valve}_lts_voltage"]), "reference": (LTS_REFERENCE[valve], "V")}
                for valve in ("inlet", "delivery")
            },
        },
    }


def _toml_value(v) -> str:
    """One TOML value: a tuple is a quantity ``(value, unit)``, a string with newlines a literal block."""
    if isinstance(v, tuple):  # a quantity: (value, unit)
        return f"{{ value = {_toml_value(v[0])}, unit = {_toml_value(v[1])} }}"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return f"'''\n{v}'''" if "\n" in v else '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(v) if isinstance(v, int) else repr(float(v))


def _toml_text(doc: dict, header: list[str]) -> str:
    """TOML text of ``doc``: dicts are tables, lists of dicts arrays of tables, tuples ``{ value, unit }``.

    Parameters
    ----------
    doc : dict
    header : list of str
        Comment lines for the top of the file.

    Returns
    -------
    str
    """
    lines = [f"# {h}" for h in header]

    def table(path: str, node: dict, array: bool = False) -> None:
        scalars = [(k, v) for k, v in node.items() if not isinstance(v, dict) and not _is_table_array(v)]
        if array or (path and scalars):
            lines.extend(["", f"[[{path}]]" if array else f"[{path}]"])
        elif scalars:  # the root's keys, after the header
            lines.append("")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in scalars)
        for k, v in node.items():
            sub = f"{path}.{k}" if path else k
            if isinstance(v, dict):
                table(sub, v)
            elif _is_table_array(v):
                for item in v:
                    table(sub, item, array=True)

    table("", doc)
    return "\n".join(lines) + "\n"


def _is_table_array(v) -> bool:
    """Whether ``v`` is written as an array of tables (a non-empty list of dicts)."""
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def write_tdms(path: Path, rec: Recording, segment: int = 1000) -> None:
    """The recording as LabVIEW TDMS: one segment per ``segment`` samples, waveform timing, volts.

    Parameters
    ----------
    path : Path
    rec : Recording
    segment : int
        Samples per segment (the DAQ's buffer).
    """
    root = RootObject(
        {
            "name": "rig_run",
            "title": f"{RIG}: pump run, {CONDITION} condition at {SPEED}",
            "author": "SYNTHETIC",
            "description": f"SYNTHETIC (not measured): {GENERATOR}, seed {rec.truth['seed']}",
            "datetime": np.datetime64(RECORDED),
        }
    )
    groups = [
        GroupObject("DAQ", {"description": "analog inputs: pressure transducers and piston LVDT"}),
        GroupObject("Laser", {"description": "laser triangulation sensors (their controller's analog outputs)"}),
    ]
    with TdmsWriter(path) as writer:
        for first in range(0, rec.samples, segment):
            objects = [root, *groups] if first == 0 else []
            for name, ch in rec.channels.items():
                props = {
                    "unit_string": "V",
                    "wf_increment": 1.0 / SAMPLE_RATE,
                    "wf_start_offset": 0.0,
                    "wf_start_time": np.datetime64(RECORDED),
                    "wf_samples": rec.samples,
                    "NI_ChannelName": ch.name,
                    "description": ch.description,
                }
                data = rec.raw[name][first : first + segment]
                objects.append(ChannelObject(ch.group, ch.name, data, props if first == 0 else None))
            writer.write_segment(objects)


def csv_text(rec: Recording) -> str:
    """The lab's CSV export: ``;``, decimal comma, ``#`` comments, ``NaN`` cells (CRLF added on writing).

    Time has 4 decimals (exact at 10 kHz), volts 6 (1 uV, at most 7 significant digits).

    Parameters
    ----------
    rec : Recording

    Returns
    -------
    str
    """
    time = np.arange(rec.samples) / SAMPLE_RATE
    columns = [np.char.mod(f"%.{CSV_DECIMALS['time']}f", time)]
    columns += [np.char.mod(f"%.{CSV_DECIMALS['volts']}f", rec.raw[name]) for name in rec.channels]
    columns = [np.char.replace(np.char.replace(c, "nan", "NaN"), ".", ",") for c in columns]
    lines = [
        f"# Prüfstand: {RIG}, Messung rig_run, {RECORDED:%d.%m.%Y %H:%M:%S}, Abtastrate {SAMPLE_RATE:.0f} Hz",
        f"# SYNTHETIC (nicht gemessen): {GENERATOR}, Seed {rec.truth['seed']}",
        ";".join(["Zeit (s)", *(ch.header for ch in rec.channels.values())]),
    ]
    lines += [";".join(row) for row in zip(*columns, strict=True)]
    return "\n".join(lines) + "\n"


def map_text(rec: Recording, kind: str) -> str:
    """A channel map (TOML) for the TDMS file (``kind="tdms"``) or the CSV export (``"csv"``).

    The TDMS map states the pump speed; the CSV map leaves it to be estimated from the piston position.

    Parameters
    ----------
    rec : Recording
    kind : {"tdms", "csv"}

    Returns
    -------
    str
    """
    entries = {}
    if kind == "csv":
        entries["time"] = {"source": "Zeit (s)"}
    for name, ch in rec.channels.items():
        entries[name] = {"source": f"{ch.group}/{ch.name}" if kind == "tdms" else ch.header, **ch.conversion}
    doc = {"channels": entries}
    if kind == "tdms":
        doc["attributes"] = {"pump_speed_rpm": rec.truth["condition"]["speed"][0]}
    header = [
        f"Channel map for datasets/rig/rig_run.{kind} (SYNTHETIC recording: {GENERATOR}, seed {rec.truth['seed']})",
        CHANNEL_MAP_NOTE,
    ]
    return _toml_text(doc, header)


def flow_bench_xlsx(seed: int) -> bytes:
    """The flow-bench workbook: a notes sheet, then the runs of ``generate_cd_runs.py`` on "Messungen".

    One data row (:data:`DUPLICATED_ROW`) is entered twice. Dates are fixed, so the bytes are too.

    Parameters
    ----------
    seed : int
        The seed passed to ``generate_cd_runs.generate``.

    Returns
    -------
    bytes
    """
    runs = pd.read_csv(io.StringIO(cd_runs_csv(seed)), comment="#")
    data = pd.DataFrame(
        {
            "Öffnung (mm)": runs["opening [mm]"],
            "Volumenstrom (L/min)": runs["flow_rate [L/min]"],
            "Druckdifferenz (kPa)": runs["pressure_drop [kPa]"],
            "Temperatur (degC)": runs["temperature [degC]"],
        }
    )
    data = pd.concat([data.iloc[: DUPLICATED_ROW + 1], data.iloc[DUPLICATED_ROW:]], ignore_index=True)
    notes = pd.DataFrame(
        [
            "Durchflussprüfstand: Cd-Kennlinie des Rückschlagventils, Spaltweite mit Fühlerlehren eingestellt",
            f"SYNTHETIC (nicht gemessen): {GENERATOR} mit datasets/generate_cd_runs.py, Seed {seed}",
            "Öl: rho 876 kg/m³, mu 0,0683 Pa s bei 40 °C; Bohrung d_port 10,48 mm",
            "Messwerte: Blatt 'Messungen'",
            f"Datum: {RECORDED:%d.%m.%Y}",
        ]
    )
    buffer = io.BytesIO()
    with pd.ExcelWriter(buffer, engine="openpyxl") as writer:
        props = writer.book.properties
        props.created = RECORDED
        props.creator = props.last_modified_by = "SYNTHETIC"
        notes.to_excel(writer, sheet_name="Hinweise", index=False, header=False)
        data.to_excel(writer, sheet_name="Messungen", index=False)
    return _fixed_zip_dates(buffer.getvalue())


def _fixed_zip_dates(data: bytes) -> bytes:
    """The zip archive ``data`` with every member, and the workbook's modification date, dated :data:`RECORDED`.

    openpyxl stamps the time of saving on both.
    """
    stamp = f"{RECORDED:%Y-%m-%dT%H:%M:%SZ}".encode()
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            body = src.read(info)
            if info.filename == "docProps/core.xml":
                body = re.sub(rb"(<dcterms:modified[^>]*>)[^<]*", rb"\g<1>" + stamp, body)
            dst.writestr(zipfile.ZipInfo(info.filename, RECORDED.timetuple()[:6]), body, zipfile.ZIP_DEFLATED)
    return out.getvalue()


def generate(out_dir: Path, seed: int = SEED) -> list[Path]:
    """Write the six files of the rig recording into ``out_dir``, all or nothing (overwriting).

    Parameters
    ----------
    out_dir : Path
    seed : int

    Returns
    -------
    list of Path
    """
    rec = record(seed)
    truth_header = [
        f"SYNTHETIC rig recording: the values that generated datasets/rig/ ({GENERATOR}, seed {seed}).",
        "Quantities are { value, unit }; samples are 0-based indices into the recording (inclusive spans).",
    ]
    contents = {
        "rig_run.csv": csv_text(rec).replace("\n", "\r\n").encode("utf-8-sig"),
        "rig_map_tdms.toml": map_text(rec, "tdms").encode(),
        "rig_map_csv.toml": map_text(rec, "csv").encode(),
        "flow_bench.xlsx": flow_bench_xlsx(seed),
        "truth.toml": _toml_text(rec.truth, truth_header).encode(),
    }
    writers = {out_dir / "rig_run.tdms": lambda p: write_tdms(p, rec)}
    writers.update({out_dir / name: (lambda p, b=body: p.write_bytes(b)) for name, body in contents.items()})
    return write_files(writers, overwrite=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description="Generate the synthetic rig recording (datasets/rig/).")
    ap.add_argument("--out-dir", type=Path, default=Path(__file__).with_name("rig"))
    ap.add_argument("--seed", type=int, default=SEED)
    args = ap.parse_args(argv)
    for p in generate(args.out_dir, args.seed):
        print(f"wrote {p} ({p.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
