"""The report page: one self-contained HTML file (figures embedded as data URIs, no script, no network).

:func:`render_page` reads only the ``results.json`` dict that the workflow assembles (every number on
the page is in it) and the PNG files it names; it computes nothing but formatting.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

__all__ = ["render_page"]

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:0 auto;max-width:1180px;padding:0 18px 60px;
color:#1d1d1f;line-height:1.45}
h1{margin-top:28px}h2{border-bottom:2px solid #ddd;padding-bottom:4px;margin-top:40px}h3{margin-top:26px}
table{border-collapse:collapse;margin:10px 0 16px;font-size:14px}th,td{border:1px solid #ccc;padding:4px 8px;
text-align:right}th{background:#f3f3f3}td.l,th.l{text-align:left}
.ok{color:#176b2c;font-weight:600}.failed,.skipped{color:#b00020;font-weight:600}.note{color:#555;font-size:13px}
.banner{padding:10px 14px;border-radius:6px;margin:14px 0}.banner.ok{background:#e8f5e9}
.banner.failed{background:#fdecea}
img{max-width:100%;border:1px solid #eee;margin:6px 0}code{background:#f5f5f5;padding:1px 4px}
nav a{margin-right:14px}
"""


def _e(x) -> str:
    return html.escape(str(x))


def _num(x, digits: int = 4) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        return f"{x:.{digits}g}"
    return _e(x)


def _table(head: list[str], rows: list[list], left: int = 1) -> str:
    th = "".join(f'<th class="{"l" if i < left else ""}">{_e(h)}</th>' for i, h in enumerate(head))
    body = "".join(
        "<tr>" + "".join(f'<td class="{"l" if i < left else ""}">{c}</td>' for i, c in enumerate(r)) + "</tr>"
        for r in rows
    )
    return f"<table><tr>{th}</tr>{body}</table>"


def _img(root: Path, rel: str, alt: str) -> str:
    path = root / rel
    if not path.is_file():
        return f'<p class="failed">figure {_e(rel)} is missing</p>'
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{_e(alt)}" src="data:image/png;base64,{data}">'


def _figures(results: dict, root: Path, stage: str) -> str:
    return "".join(_img(root, f, f"{stage}: {Path(f).stem}") for f in results["figures"].get(stage, []))


def _status(stage: dict) -> str:
    s = stage["status"]
    return f'<span class="{s}">{s}</span>' + (f" — {_e(stage['message'])}" if stage.get("message") else "")


def _pm(value, u, digits=5) -> str:
    return f"{_num(value, digits)} ± {_num(u, 2)}"


# ----------------------------------------------------------------------------------------------
# sections
# ----------------------------------------------------------------------------------------------


def _summary(results: dict) -> str:
    rows = [[_e(k), _e(v["value"]), _e(v["source"])] for k, v in results["summary"].items()]
    out = ["<h2 id='summary'>Summary</h2>"]
    failed = [n for n, s in results["stages"].items() if s["status"] != "ok"]
    if failed:
        out.append(
            '<div class="banner failed">Not every calibration succeeded: '
            + ", ".join(f"<b>{_e(n)}</b> ({_e(results['stages'][n]['status'])})" for n in failed)
            + ". Their numbers are not results; what depends on them was not computed.</div>"
        )
    else:
        out.append(
            '<div class="banner ok">Every calibration converged; the predictions below carry their uncertainty.</div>'
        )
    out.append(
        _table(["quantity", "value (± standard uncertainty)", "from"], rows)
        + "<p class='note'>Standard uncertainties (k = 1) unless an interval is given. Data: the shipped datasets "
        "(synthetic where labelled so in datasets/README.md).</p>"
    )
    return "".join(out)


#: the optics tables: (heading, result key of the items, [(column, value of an item)], note)
_OPTICS = {
    "refractive": (
        "refractive indices (Eq. 30)",
        "materials",
        [
            ("material", lambda k, m: _e(k)),
            ("n", lambda k, m: _num(m["n"], 5)),
            ("paper n", lambda k, m: _num(m["paper"].get("paper_n"), 4)),
            ("Eq. 31 [%]", lambda k, m: _num(m["u_eq31_percent"], 3)),
            ("paper Eq. 31 [%]", lambda k, m: _num(m["paper"].get("paper_u_eq31_percent"), 4)),
            ("GUM u [%]", lambda k, m: _num(m["u_gum_percent"], 3)),
            ("MC u [%]", lambda k, m: _num(m["monte_carlo"]["std_percent"], 3)),
            ("MC 95 %", lambda k, m: "[{}, {}]".format(*(_num(x, 5) for x in m["monte_carlo"]["ci95"]))),
            ("GUM validated (JCGM 101 §8)", lambda k, m: _num(m["monte_carlo"]["gum_validated"])),
        ],
        "",
    ),
    "lts": (
        "LTS actual scale factors (Eqs. 32-41)",
        "manifolds",
        [
            ("manifold", lambda k, m: _e(k)),
            ("scale factor [mm/V]", lambda k, m: _num(m["scale_factor_mm_per_v"], 5)),
            ("paper [mm/V]", lambda k, m: _num(m["paper"].get("paper_scale_factor"), 4)),
            ("Eq. 31 [%]", lambda k, m: _num(m["u_eq31_percent"], 3)),
            ("paper Eq. 31 [%]", lambda k, m: _num(m["paper"].get("paper_u_eq31_percent"), 4)),
            ("GUM u [%]", lambda k, m: _num(m["u_gum_percent"], 3)),
            ("MC u [%]", lambda k, m: _num(m["monte_carlo"]["std_percent"], 3)),
            ("linearity [µm]", lambda k, m: _num(m["linearity_um"], 3)),
        ],
        "<p class='note'>The Monte Carlo standard uncertainty of each scale factor is what the contact fits and "
        "the pump predictions carry forward.</p>",
    ),
}


def _optics(results: dict, root: Path) -> str:
    out = ["<h2 id='optics'>Optics chain: refractive indices → LTS scale factors → positions</h2>"]
    for name, st in results["stages"].items():
        if st["kind"] not in _OPTICS:
            continue
        heading, key, columns, note = _OPTICS[st["kind"]]
        out.append(f"<h3>{_e(name)}: {heading} — {_status(st)}</h3>")
        if st["status"] == "ok":
            rows = [[cell(k, m) for _, cell in columns] for k, m in st["data"][key].items()]
            out.append(_table([c for c, _ in columns], rows) + note)
        out.append(_figures(results, root, name))
    return "".join(out)


def _cd(results: dict, root: Path) -> str:
    out = []
    for name, st in results["stages"].items():
        if st["kind"] != "cd":
            continue
        out.append(f"<h2 id='cd'>Discharge coefficient ({_e(name)}) — {_status(st)}</h2>")
        d = st["data"]
        if d:
            rows = [
                [
                    _e(n),
                    _num(p["value"], 6),
                    _num(p["stderr"], 3),
                    f"[{_num(p['ci95'][0], 5)}, {_num(p['ci95'][1], 5)}]",
                ]
                for n, p in d["parameters"].items()
            ]
            out.append(_table(["coefficient", "value", "std. error", "95 % interval"], rows))
            lo, hi = d["reynolds_range"]
            out.append(
                f"<p>{d['n_points']} points, openings {', '.join(_num(x) for x in d['openings_mm'])} mm; "
                f"valid for Re {_num(lo)} to {_num(hi)}; Cd residual std {_num(d['cd_residual_std'], 3)}; "
                f"reduced chi-square {_num(d['chi2_reduced'], 3)}; largest relative difference from the paper's "
                f"Eq. 28 over the range {_num(100 * d['max_relative_difference_from_eq28'], 3)} %; "
                f"does Cd depend on the opening? F-test p = {_num(d['opening_dependence_p_value'], 3)}. "
                f"Converged: {_num(d['success'])} ({_e(d['message'])}).</p>"
            )
        out.append(_figures(results, root, name))
    return "".join(out)


def _contact(results: dict, root: Path) -> str:
    out = ["<h2 id='contact'>Seat and stop contact (LTS traces)</h2>"]
    for name, st in results["stages"].items():
        if st["kind"] != "contact":
            continue
        out.append(f"<h3>{_e(name)} — {_status(st)}</h3>")
        d = st["data"]
        if not d:
            continue
        scale = d.get("scale_factor") or {}
        rows = []
        for n in d["parameter_order"]:
            p = d["parameters"][n]
            lo, hi = p["ci95_profile"]
            rows.append(
                [
                    _e(n),
                    _num(p["value"], 5),
                    _num(p["stderr"], 3),
                    _num(scale.get("stderr_with_scale", {}).get(n), 3),
                    f"[{_num(lo, 4)}, {_num(hi, 4)}]",
                    f"<b>{_e(p['identifiability'])}</b>" + (f" (bound {_num(p['bound'], 4)})" if p["bound"] else ""),
                    _e(p["unit"]),
                    _e(p.get("note", "")),
                ]
            )
        out.append(
            _table(
                [
                    "parameter",
                    "value",
                    "std. error (fit)",
                    "with scale factor",
                    "95 % profile interval",
                    "verdict",
                    "unit",
                    "note",
                ],
                rows,
            )
        )
        exps = "; ".join(
            f"{_e(Path(e['source']).name)}: {_num(e['speed_rpm'], 5)} rpm, {e['revolutions']} rev., noise "
            f"{_num(e['position_sigma_um'], 3)} µm / {_num(e['pressure_sigma_kpa'], 3)} kPa"
            for e in d["experiments"]
        )
        pairs = ", ".join(f"{_e(a)}–{_e(b)} ({r:+.3f})" for a, b, r in d["correlated_pairs"]) or "none"
        out.append(
            f"<p>{_e(d['valve'])} valve, {d['n_samples']} samples in {d['n_windows']} windows of firm contact; "
            f"rms residual {_num(d['rms_residual_um'], 3)} µm, reduced chi-square {_num(d['chi2_reduced'], 3)}; "
            f"IPOPT {_e(d['status'])} in {d['iterations']} iterations. Correlations above 0.95: {pairs}.</p>"
            f"<p class='note'>Data: {exps}.</p>"
        )
        if scale:
            out.append(
                f"<p class='note'>Scale factor: relative standard uncertainty {_num(100 * scale['u_relative'], 3)} %; "
                "refitting with every position scaled by 1 % gives d ln p / d ln s = "
                + ", ".join(f"{_e(k)} {_num(v, 3)}" for k, v in scale["sensitivity"].items())
                + ".</p>"
            )
        out.append(_figures(results, root, name))
    return "".join(out)


def _predictions(results: dict, root: Path) -> str:
    out = ["<h2 id='pump'>Pump predictions with intervals</h2>"]
    pumps = [(n, s) for n, s in results["stages"].items() if s["kind"] == "pump"]
    for name, st in pumps:
        out.append(f"<p>{_e(name)} — {_status(st)}</p>")
        d = st["data"]
        if st["status"] != "ok" or not d:
            continue
        out.append(
            f"<p>{d['samples']} Monte Carlo samples per condition (seed {d['seed']}), each a cyclic steady state "
            f"warm-started from the nominal one; first order (GUM) from {d['gum_points']} central-difference "
            "solves along the principal axes of each calibrated group. Calibrated groups: "
            + "; ".join(f"<b>{_e(g['name'])}</b> ({_e(g['label'])})" for g in d["groups"])
            + ".</p>"
        )
        if d["held_fixed"]:
            out.append(
                "<p class='note'>Held at the parameter set's value (the data bound them on one side or not at all): "
                + "; ".join(
                    f"{_e(h['recipe'])} {_e(h['parameter'])} ({_e(h['identifiability'])}"
                    + (f", bound {_num(h['bound'], 3)}" if h["bound"] else "")
                    + f"; used {_num(h['used'], 4)} {_e(h['unit'])})"
                    for h in d["held_fixed"]
                )
                + ".</p>"
            )
        out.append("<h3>Delivery against the paper's Table 6</h3>")
        rows = []
        for c, entry in d["conditions"].items():
            p = entry["predictions"]["delivery"]
            t6 = d["nominal"][c]["paper_table6_cc_per_rev"]
            mc = p["monte_carlo"] or {}
            rows.append(
                [
                    _e(c),
                    _num(p["nominal"], 5),
                    f"[{_num(mc.get('ci95', [None])[0], 5)}, {_num(mc.get('ci95', [None, None])[1], 5)}]",
                    f"[{_num(p['gum']['ci95'][0], 5)}, {_num(p['gum']['ci95'][1], 5)}]",
                    _num(t6["modelled"], 4),
                    _num(t6["measured"], 4),
                    _num(d["nominal"][c]["displaced_volume_cc"], 4),
                ]
            )
        out.append(
            _table(
                [
                    "condition",
                    "delivery [cc/rev]",
                    "Monte Carlo 95 %",
                    "GUM 95 %",
                    "paper modelled",
                    "paper measured",
                    "displaced [cc]",
                ],
                rows,
            )
        )
        out.append("<h3>Every prediction</h3>")
        rows = []
        for c, entry in d["conditions"].items():
            for _, p in entry["predictions"].items():
                mc, chk = p["monte_carlo"], p["jcgm101_section8"]
                verdict = "-"
                if chk:
                    noise = "within" if chk["within_sampling_noise"] else "beyond"
                    verdict = (
                        "<span class='ok'>agree</span>"
                        if chk["validated"]
                        else f"<span class='failed'>do not agree</span>: endpoint differences {_num(chk['d_low'], 2)}, "
                        f"{_num(chk['d_high'], 2)} &gt; tolerance {_num(chk['tolerance'], 2)}; {noise} 2 standard "
                        f"errors of the MC endpoints; second-order term {_num(p['gum']['nonlinearity'], 2)} u"
                    )
                rows.append(
                    [
                        _e(c),
                        _e(p["label"]),
                        _e(p["unit"]),
                        _num(p["nominal"], 6),
                        f"[{_num(mc['ci95'][0], 6)}, {_num(mc['ci95'][1], 6)}]" if mc else "-",
                        _num(mc["std"], 2) if mc else "-",
                        f"[{_num(p['gum']['ci95'][0], 6)}, {_num(p['gum']['ci95'][1], 6)}]",
                        _num(p["gum"]["u"], 2),
                        _num(mc["contains_nominal"]) if mc else "-",
                        verdict,
                    ]
                )
            if entry["failed_points"]:
                rows.append(
                    [
                        _e(c),
                        f"{entry['failed_points']} solves failed or were invalid (left out): "
                        + _e("; ".join(entry["failure_reasons"])),
                        "",
                        "",
                        "",
                        "",
                        "",
                        "",
                        "",
                        "",
                    ]
                )
        out.append(
            _table(
                [
                    "condition",
                    "prediction",
                    "unit",
                    "nominal",
                    "Monte Carlo 95 %",
                    "MC u",
                    "GUM 95 %",
                    "GUM u",
                    "MC interval holds nominal",
                    "MC and GUM (JCGM 101 §8, 2 digits)",
                ],
                rows,
                left=3,
            )
            + "<p class='note'>JCGM 101 §8: the GUM interval is validated when both its endpoints lie within the "
            "numerical tolerance (half a unit in the second significant digit of u) of the Monte Carlo ones. With a "
            "few hundred samples the Monte Carlo endpoints are themselves uncertain by more than that (bootstrap "
            "standard errors, <code>ci95_endpoint_se</code> in results.json): where the differences are within two of "
            "them, the disagreement may be sampling noise; raise <code>--samples</code> to settle it. The second-order "
            "term is the largest (y(+σ) + y(−σ) − 2y)/2 over one standard deviation σ along a principal axis of a "
            "calibrated group, in units of the GUM u: where it is a sizeable fraction of u, the prediction is not "
            "linear over the calibrated uncertainty, the first-order interval is too narrow, and the Monte Carlo "
            "interval is the one to use.</p>"
        )
        out.append(_figures(results, root, name))
    return "".join(out)


def _force_budget(results: dict) -> str:
    fb = results.get("force_budget")
    out = ["<h2 id='forces'>Force budget: the paper's Section 5 claims</h2>"]
    if not fb:
        return "".join(out) + "<p>Not available (the pump predictions did not run).</p>"
    paper = fb["paper"]
    h = fb.get("stiction_film_h_m")
    out.append(
        "<p>The paper finds stiction and flow forces negligible: steady and transient flow forces of "
        f"{_num(paper['steady_flow_n'])} and {_num(paper['transient_flow_n'])} N at the delivery valve's opening "
        f"against a pressure force above {_num(paper['pressure_n_above'])} N (estimated from the measured "
        "position), and stiction ruled out by comparing runs with and without it against the measurements "
        "(its Figure 16). Below, the model's own evaluation over the nominal periodic revolution: the largest "
        "|F| of each term while the disc is between seat and stop (the terms are evaluated even though the "
        "dynamics leave them out), against the largest pressure force in the same phase. A term below "
        f"{_num(100 * fb['threshold'])} % of it counts as negligible.</p>"
    )
    rows = []
    for c, valves in fb["conditions"].items():
        for v, t in valves.items():
            rows.append(
                [
                    _e(c),
                    _e(v),
                    _num(t["pressure"], 4),
                    _num(t["stiction"], 3),
                    _num(100 * t["stiction_ratio"], 3),
                    _verdict(t["stiction_negligible"]),
                    _num(t["steady_flow"], 3),
                    _num(t["transient_flow"], 3),
                    _num(100 * t["flow_ratio"], 3),
                    _verdict(t["flow_forces_negligible"]),
                ]
            )
    out.append(
        _table(
            [
                "condition",
                "valve",
                "pressure [N]",
                "stiction [N]",
                "stiction / pressure [%]",
                "stiction",
                "steady flow [N]",
                "transient flow [N]",
                "flow / pressure [%]",
                "flow forces",
            ],
            rows,
            left=2,
        )
    )
    out.append(
        "<p class='note'>Stiction here is Eq. 16 with the film thickness h = "
        + (f"{_num(h * 1e6, 3)} µm" if h else "of the parameter set")
        + " (not in the paper: assumed). It scales with 1/(x + h)³, so near the seat it is set by h, which the "
        "paper could not measure and which its Figure 16 suggests is larger, or the disc tilts. The transient "
        "flow force is Eq. 19 with the model's dQ/dt, which includes the fast pressure transients at valve "
        "events; the paper's 2.2 N assumes the flow follows the disc motion.</p>"
    )
    return "".join(out)


def _verdict(negligible: bool) -> str:
    return "<span class='ok'>negligible</span>" if negligible else "<span class='failed'>not negligible</span>"


def _budgets(results: dict) -> str:
    out = ["<h2 id='budgets'>Uncertainty budgets: what drives each prediction's interval</h2>"]
    for st in results["stages"].values():
        if st["kind"] != "pump" or st["status"] != "ok":
            continue
        d = st["data"]
        groups = [g["name"] for g in d["groups"]]
        rows = []
        for c, entry in d["conditions"].items():
            for _, p in entry["predictions"].items():
                share = p["gum"]["budget_share"]
                top = max(share, key=share.get) if share else "-"
                rows.append([_e(c), _e(p["label"])] + [_num(100 * share[g], 3) for g in groups] + [f"<b>{_e(top)}</b>"])
        out.append(
            _table(["condition", "prediction"] + [f"{g} [%]" for g in groups] + ["dominant"], rows, left=2)
            + "<p class='note'>Share of the first-order variance; the groups are independent, so the shares add up "
            "to 100 %.</p>"
        )
    return "".join(out)


def _provenance(results: dict) -> str:
    out = ["<h2 id='provenance'>Provenance</h2>"]
    out.append(
        f"<p>Command: <code>{_e(results['command'])}</code><br>Created {_e(results['created'])}; recipes in "
        f"<code>{_e(results['recipes'])}</code>.</p>"
    )
    out.append(_table(["package", "version"], [[_e(k), _e(v)] for k, v in results["versions"].items()]))
    rows = []
    for name, st in results["stages"].items():
        files = "<br>".join(
            f"{_e(k)}: {_e(Path(f['path']).name)} <code>{_e(f['sha256'][:16])}</code>"
            for k, fs in st.get("inputs", {}).items()
            for f in fs
        )
        rows.append(
            [
                _e(name),
                _e(st["kind"]),
                _status(st),
                f"<code>{_e(st['hash'][:16])}</code>",
                "cache" if st.get("cached") else "this run",
                _num(st["wall_time_s"], 3),
                _e(st["created"]),
                files,
            ]
        )
    out.append(
        _table(
            ["recipe", "kind", "status", "content hash", "result from", "run time [s]", "created", "inputs (sha256)"],
            rows,
        )
    )
    return "".join(out)


def render_page(results: dict, root: str | Path) -> str:
    """The whole page as HTML text; ``root`` is the folder the figure paths in ``results`` are under."""
    root = Path(root)
    nav = "".join(
        f'<a href="#{a}">{t}</a>'
        for a, t in (
            ("summary", "Summary"),
            ("optics", "Optics"),
            ("cd", "Cd"),
            ("contact", "Contact"),
            ("pump", "Predictions"),
            ("forces", "Forces"),
            ("budgets", "Budgets"),
            ("provenance", "Provenance"),
        )
    )
    body = "".join(
        [
            f"<h1>{_e(results['title'])}</h1><nav>{nav}</nav>",
            _summary(results),
            _optics(results, root),
            _cd(results, root),
            _contact(results, root),
            _predictions(results, root),
            _force_budget(results),
            _budgets(results),
            _provenance(results),
        ]
    )
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><link rel='icon' href='data:,'>"
        f"<title>{_e(results['title'])}</title><style>{_CSS}</style></head><body>{body}</body></html>\n"
    )
