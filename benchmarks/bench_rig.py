"""Rig data as it comes: import + delivery-seat fit on the shipped recording, and what each artefact costs.

SYNTHETIC data: ``datasets/rig/`` (``datasets/generate_rig_recording.py``, seed 20261216): 9000 samples
at 10 kHz, 8 whole revolutions at 612 rpm, raw volts, a 120 us LTS lag, laser dropouts at the ADC rail,
ten EMI spikes on the cylinder pressure, a 5 ms DAQ gap, an open disc's 0.1 mm wobble; hidden delivery
seat k 2.2e6 N/m, c 700 N s/m (``datasets/rig/truth.toml``).

Timed in the same run:

- ``calibrate import`` of the TDMS and the CSV file, against the bare read of the same TDMS file with
  npTDMS (what any converter pays before it converts, checks or writes anything): the ratio;
- the delivery fit (k_seat, c_seat; no profiles, as the issue's budget) on the imported trace.

And, to show what the handling buys, the same fit with each correction taken away: without the delay
(the map's ``delay`` removed), with the spikes kept (``--keep-outliers``). Each row gives the estimates,
their standard errors and the standardised errors z = (estimate - truth) / standard error.

Run: ``python benchmarks/bench_rig.py [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import tomllib
from pathlib import Path

from checkvalve.estimation.contact import ContactSettings, fit_contact, prepare_experiment
from checkvalve.estimation.lts_positions import load_lts_manifolds
from checkvalve.io import read_traces
from checkvalve.io.rig import import_recording
from checkvalve.parameters import load_parameters

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "datasets" / "rig"
FREE = ("k_seat", "c_seat")


def timed(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def seat_fit(trace: Path, settings: ContactSettings):
    pset = load_parameters()
    manifold = load_lts_manifolds(ROOT / "datasets" / "lts_geometry.toml")["delivery"]
    e = prepare_experiment(read_traces(trace), "delivery", pset, settings, str(trace), manifold)
    return fit_contact([e], pset, "delivery", FREE, settings, profiles=False)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed repetitions (the median is shown)")
    args = ap.parse_args(argv)
    truth = tomllib.loads((RIG / "truth.toml").read_text())["seats"]["delivery"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        from nptdms import TdmsFile

        _, t_read = timed(lambda: TdmsFile.read(RIG / "rig_run.tdms").as_dataframe(), args.repeat)
        _, t_tdms = timed(
            lambda: import_recording(RIG / "rig_run.tdms", RIG / "rig_map_tdms.toml", tmp / "t.h5", overwrite=True),
            args.repeat,
        )
        _, t_csv = timed(
            lambda: import_recording(RIG / "rig_run.csv", RIG / "rig_map_csv.toml", tmp / "c.h5", overwrite=True),
            args.repeat,
        )
        nodelay = tmp / "nodelay.toml"
        nodelay.write_text("".join(x for x in (RIG / "rig_map_tdms.toml").open() if not x.startswith("delay")))
        import_recording(RIG / "rig_run.tdms", nodelay, tmp / "nd.h5")
        n = len(read_traces(tmp / "t.h5"))
        handled = ContactSettings(mask_invalid=True)
        fit, t_fit = timed(lambda: seat_fit(tmp / "t.h5", handled), args.repeat)
        rows = [
            ("all artefacts handled", fit),
            ("LTS delay not applied", seat_fit(tmp / "nd.h5", handled)),
            (
                "spikes kept (--keep-outliers)",
                seat_fit(tmp / "t.h5", ContactSettings(mask_invalid=True, reject_outliers=False)),
            ),
        ]
    print(f"shipped rig recording (SYNTHETIC): {n} samples")
    print(f"  bare npTDMS read          {t_read * 1e3:8.1f} ms")
    print(f"  calibrate import (TDMS)   {t_tdms * 1e3:8.1f} ms   ratio to the bare read {t_tdms / t_read:.1f}")
    print(f"  calibrate import (CSV)    {t_csv * 1e3:8.1f} ms")
    print(f"  delivery seat fit         {t_fit:8.2f} s    ({fit.n_samples} samples in {fit.n_windows} windows)")
    print(f"  import + fit              {t_tdms + t_fit:8.2f} s    (goal: 30 s)")
    print()
    print(f"  {'case':32s}{'k_seat [N/m]':>14s}{'se':>10s}{'z':>7s}{'c_seat [N s/m]':>16s}{'se':>8s}{'z':>7s}")
    for label, r in rows:
        cells = []
        for name in FREE:
            p, true = r.estimate(name), truth[name]["value"]
            cells.append(f"{p.value:14.5g}{p.stderr:10.3g}{(p.value - true) / p.stderr:7.2f}")
        print(f"  {label:32s}" + "".join(cells))
    print(f"  {'truth':32s}{truth['k_seat']['value']:14.5g}{'':17s}{truth['c_seat']['value']:14.5g}")


if __name__ == "__main__":
    main()
