"""The whole calibration through the Python API, on the shipped datasets (about a minute on 2 cores).

Each step prints its result's summary and saves its figures into the output folder::

    python examples/calibration_walkthrough.py --out walkthrough/

1. refractive indices and LTS scale factors (the optics stages, Eqs. 29-41);
2. the discharge coefficient (Eq. 27) from ``datasets/cd_runs.csv``, and again from a pandas DataFrame;
3. the rig recording ``datasets/rig/rig_run.tdms`` through its channel map into a trace file;
4. the delivery seat from that trace (invalid samples masked; no profile likelihoods, for speed);
5. the cyclic steady state at baseline with the calibrated overlays;
6. the calibrated uncertainty carried into the baseline predictions (8 Monte Carlo samples).

In a notebook, the same calls show their results as tables and ``result.plot()`` as figures.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import pandas as pd

import checkvalve
from checkvalve.workflow.optics_stages import calibrate_lts_geometry, calibrate_refractive

DATASETS = Path(__file__).resolve().parents[1] / "datasets"


def step(title: str) -> None:
    print(f"\n=== {title} ===\n", flush=True)


def save(fig, out: Path, name: str) -> None:
    path = out / f"{name}.png"
    fig.savefig(path, dpi=100)
    print(f"  saved {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: a new temporary folder)")
    out = parser.parse_args().out or Path(tempfile.mkdtemp(prefix="checkvalve-walkthrough-"))
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    step("1. refractive indices and LTS scale factors")
    refractive = calibrate_refractive(DATASETS / "refractive_index.toml", out / "refractive", force=True)
    print(refractive.summary())
    indices = out / "refractive" / "refractive.json"
    lts = calibrate_lts_geometry(DATASETS / "lts_geometry.toml", out / "lts", indices, force=True)
    print(lts.summary())
    print(f"  figures in {out / 'refractive'} and {out / 'lts'}")

    step("2. discharge coefficient (Eq. 27) from the flow bench")
    cd = checkvalve.fit_cd(DATASETS / "cd_runs.csv", out=out / "cd")  # also writes cd_fit.json, cd_overlay.toml
    print(cd.summary())
    save(cd.plot(), out, "cd_fit")
    save(cd.plot("residuals"), out, "cd_residuals")
    frame = pd.read_csv(DATASETS / "cd_runs.csv", comment="#")  # columns "opening [mm]", "flow_rate [L/min]", ...
    from_frame = checkvalve.fit_cd(frame)
    print(f"\n  from a DataFrame ({len(frame)} rows): coefficients {from_frame.coefficients.round(5).tolist()}")
    print(f"  largest difference from the file's fit: {abs(from_frame.coefficients - cd.coefficients).max():.1e}")

    step("3. rig recording -> trace file")
    rig = DATASETS / "rig"
    trace_file = out / "rig" / "trace.h5"
    trace_file.parent.mkdir(exist_ok=True)
    imported = checkvalve.import_recording(rig / "rig_run.tdms", rig / "rig_map_tdms.toml", trace_file, overwrite=True)
    print(imported.summary())
    traces = checkvalve.read_traces(trace_file)
    print(traces.to_dataframe().describe().T[["count", "min", "max"]].to_string())
    save(traces.plot(), out, "rig_traces")

    step("4. delivery seat from the rig trace")
    contact = checkvalve.fit_contact(
        trace_file,
        "delivery",
        free=("k_seat", "c_seat"),
        lts=out / "lts" / "lts.json",
        mask_invalid=True,
        profiles=False,
        out=out / "contact_rig",  # also writes contact_fit.json, contact_overlay.toml
    )
    print(contact.summary())
    save(contact.plot(), out, "contact_positions")
    save(contact.plot("residuals"), out, "contact_residuals")

    step("5. baseline with the calibrated overlays")
    overlays = [out / "cd" / "cd_overlay.toml", out / "contact_rig" / "contact_overlay.toml"]
    steady = checkvalve.simulate("baseline", overlays)
    print(steady.summary())
    save(steady.plot(), out, "baseline_revolution")

    step("6. calibrated uncertainty -> baseline predictions (8 Monte Carlo samples)")
    predictions = checkvalve.propagate(
        [out / "cd", out / "contact_rig"], conditions=("baseline",), samples=8, out=out / "pump", progress=print
    )
    for condition, entry in predictions.to_dict()["conditions"].items():  # the content of pump.json
        for p in entry["predictions"].values():
            (mc_lo, mc_hi), (gum_lo, gum_hi) = p["monte_carlo"]["ci95"], p["gum"]["ci95"]
            print(
                f"  {condition}: {p['label']:24s} {p['nominal']:10.5g} {p['unit']:9s} 95 %: Monte Carlo "
                f"[{mc_lo:.5g}, {mc_hi:.5g}], GUM [{gum_lo:.5g}, {gum_hi:.5g}]"
            )
    print(f"  pump.json and figures in {out / 'pump'}")

    print(f"\nwalkthrough done in {time.perf_counter() - t0:.0f} s; results in {out}")


if __name__ == "__main__":
    main()
