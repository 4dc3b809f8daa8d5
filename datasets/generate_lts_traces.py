"""Generate the synthetic LTS trace files ``datasets/lts_{baseline,high_pressure,high_speed}.h5`` (SYNTHETIC).

For each of the paper's three operating conditions: the pump at cyclic steady state with the Table 1
parameters (``calibrate simulate``'s model), five revolutions from top dead centre sampled at 10 kHz,
then a sensor model (normal noise, one standard deviation, then 16-bit quantisation):

- disc positions: 3 um noise, turned into LTS voltages by the exact relation of Eqs. 36-40 with the
  paper's Table 4 geometry (``datasets/lts_geometry.toml``), quantised over +-10 V (0.31 mV steps,
  about 1.1 um);
- cylinder, load and tank pressures: 3 kPa noise, quantised over 0-10 MPa (153 Pa steps);
- piston position (LVDT): 1 um noise, quantised over 0-20 mm (0.31 um steps).

The files carry the voltages, not the positions (a contact fit converts them with an LTS result),
the parameter set as TOML (the generating values), and attributes naming the generator and seed.

    python datasets/generate_lts_traces.py [--seed 20261215] [--out-dir datasets] [--revolutions 5]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from checkvalve.estimation.lts_positions import load_lts_manifolds
from checkvalve.estimation.optics import lts_voltages
from checkvalve.io import Traces, write_traces
from checkvalve.parameters import load_condition, load_parameters
from checkvalve.simulation import PumpSimulator

SEED = 20261215
CONDITIONS = ("baseline", "high_pressure", "high_speed")
POSITION_NOISE = 3e-6  # m
PRESSURE_NOISE = 3e3  # Pa
PISTON_NOISE = 1e-6  # m


def quantise(y, lo, hi, bits=16):
    step = (hi - lo) / 2**bits
    return lo + np.round((np.clip(y, lo, hi) - lo) / step) * step


def generate(out_dir: Path, seed: int = SEED, revolutions: int = 5, overwrite: bool = True) -> list[Path]:
    pset = load_parameters()
    sim = PumpSimulator(pset)
    manifolds = load_lts_manifolds(Path(__file__).with_name("lts_geometry.toml"))
    rng = np.random.default_rng(seed)
    written = []
    for name in CONDITIONS:
        cond = load_condition(name)
        ss = sim.steady_state(cond)
        tr = sim.traces(cond, ss.periodic.z0, revolutions, vo_area=ss.periodic.vo_area)
        ch = tr.channels
        n = ch["time"].size
        out = {"time": ch["time"]}
        out["piston_position"] = quantise(ch["piston_position"] + rng.normal(0, PISTON_NOISE, n), 0.0, 0.02)
        for p in ("cylinder_pressure", "load_pressure", "tank_pressure"):
            out[p] = quantise(ch[p] + rng.normal(0, PRESSURE_NOISE, n), 0.0, 10e6)
        for valve in ("inlet", "delivery"):
            x = ch[f"{valve}_position"] + rng.normal(0, POSITION_NOISE, n)
            out[f"{valve}_lts_voltage"] = quantise(lts_voltages(x, **manifolds[valve].nominal()), -10.0, 10.0)
        attrs = {
            "condition": name,
            "synthetic": "SYNTHETIC: simulated pump at cyclic steady state through a sensor model",
            "generator": "datasets/generate_lts_traces.py",
            "seed": seed,
            "noise": f"positions {POSITION_NOISE * 1e6:g} um, pressures {PRESSURE_NOISE / 1e3:g} kPa, "
            f"piston {PISTON_NOISE * 1e6:g} um (1 sd); 16-bit quantisation",
            "lts_geometry": "datasets/lts_geometry.toml (paper Table 4)",
            "vo_area_m2": ss.periodic.vo_area,
        }
        traces = Traces(
            channels=out,
            pump_speed_rpm=tr.pump_speed_rpm,
            source="simulated",
            parameters=tr.parameters,
            attributes=attrs,
        )
        written.append(write_traces(out_dir / f"lts_{name}.h5", traces, overwrite=overwrite))
    return written


def main(argv=None):
    ap = argparse.ArgumentParser(description="Generate the synthetic LTS trace files.")
    ap.add_argument("--out-dir", type=Path, default=Path(__file__).parent)
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--revolutions", type=int, default=5)
    args = ap.parse_args(argv)
    for p in generate(args.out_dir, args.seed, args.revolutions):
        print(f"wrote {p} ({p.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
