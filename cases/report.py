"""Error against run time: a scene at several resolutions, one table and one log-log plot.

A scene may name start variants, ``report_variants = {"ramp": {}, "developed": {"developed":
True}}`` (name -> parameter settings): each report value is then run once per variant, the
table gets a ``variant`` column and the plot one line style per variant. A ``--set`` of a
parameter that a variant sets overrides it, so that variant collapses onto the others and is
run once (e.g. ``--set developed=true`` runs the developed start only).

Each run goes to ``OUT/[VARIANT_]PARAM_VALUE``. A folder that already holds a finished run
(summary.json) of the same scene with the same resolved parameters, output-only settings
(``OUTPUT_ONLY``: frame, restart and progress intervals) aside, is reused instead of run again:
an interrupted report resumes where it stopped, and a long run made with ``cases run`` can be
moved into the report's folder. The code is compared too (the summary's ``code`` digest,
cases/provenance.py): a run made by other code, or by a version that did not record one, is
run again. ``rerun=True`` (``--rerun``) runs everything again regardless.
"""
from __future__ import annotations

import json
from pathlib import Path

from . import output
from .provenance import code_digest
from .runner import RunFailed, run
from .scene import OUTPUT_ONLY

FIXED_COLUMNS = ("variant", "value", "particles", "elements", "steps", "wall_s")


def _variants(scene, fixed: dict) -> list[tuple[str, dict]]:
    """(name, settings) of each start variant of the scene that the fixed settings leave distinct."""
    variants = dict(getattr(scene, "report_variants", None) or {"": {}})
    out, seen = [], []
    for name, settings in variants.items():
        eff = {k: v for k, v in settings.items() if k not in fixed}
        key = sorted((k, str(v)) for k, v in eff.items())
        if key in seen:
            continue
        seen.append(key)
        out.append((name, eff))
    return out


def _finished(scene, settings: dict, folder: Path) -> dict | None:
    """The summary of a completed run in ``folder`` by this code with the parameters
    ``settings`` resolve to (output-only ones aside), or None. The summary's own parameters are
    compared (config.json is written when a run starts, so it may belong to a later run that
    did not finish)."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if summary.get("code") != code_digest():
        if summary.get("status") == "completed":
            print(f"{folder}: made by other code (digest {summary.get('code')}, now "
                  f"{code_digest()}): running it again", flush=True)
        return None
    have = summary.get("parameters", {})
    want = json.loads(json.dumps(scene.resolve(settings), default=output._jsonable))  # as stored
    if summary.get("scene") != scene.name or summary.get("status") != "completed" or set(have) != set(want):
        return None
    same = all(have[k] == want[k] for k in want if k not in OUTPUT_ONLY)
    return summary if same and "metrics" in summary else None


def report(scene, values=None, fixed=None, out: Path = Path("runs/report"),
           rerun: bool = False) -> list[dict]:
    """Run ``scene`` once per value of its report parameter (and per start variant, if the
    scene has any); print one table and plot every metric against wall time."""
    param = scene.report_param
    values = list(values or scene.report_values)
    if not values:
        raise ValueError(f"scene '{scene.name}' has no report values; pass --dx or --values")
    fixed = dict(fixed or {})
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    variants = _variants(scene, fixed)
    total, k = len(variants) * len(values), 0
    for vname, vset in variants:
        for val in values:
            k += 1
            settings = dict(scene.report_overrides)
            settings.update(vset)
            settings.update(fixed)
            settings[param] = val
            tag = f"{vname}_{param}_{val}" if vname else f"{param}_{val}"
            s = None if rerun else _finished(scene, settings, out / tag)
            if s is not None:
                print(f"{tag}: reused the finished run in {out / tag}", flush=True)
            else:
                print(f"{tag}: running ({k} of {total}; progress on stderr)", flush=True)
                try:
                    s = run(scene, settings, out / tag)
                except RunFailed as exc:
                    print(f"{tag}: failed: {exc}")
                    continue
                print(f"{tag}: done in {s['wall_s']:.1f} s", flush=True)
            rows.append({"variant": vname or "-", "value": val, "particles": s["particles"],
                         "elements": s["elements"], "steps": s["steps"], "wall_s": s["wall_s"],
                         **s["metrics"]})
    if not rows:
        return rows
    metric_names = [k for k in rows[0] if k not in FIXED_COLUMNS]
    for r in rows[1:]:
        metric_names += [k for k in r if k not in FIXED_COLUMNS and k not in metric_names]
    print(format_table(rows, param, metric_names))
    output.write_json(out / "report.json", {"scene": scene.name, "param": param, "rows": rows})
    _plot(scene, rows, metric_names, out / "report.png")
    print(f"report: {out.resolve()} (report.json, report.png)")
    return rows


def format_table(rows, param: str, metric_names) -> str:
    """One line per run: variant, report value, count, steps, wall time, then every metric."""
    head = ["variant", param, "particles", "elements", "steps", "wall_s"] + list(metric_names)
    lines = ["  ".join(f"{h:>14s}" for h in head)]
    for r in rows:
        cells = [r["variant"], r["value"], r["particles"], r["elements"], r["steps"], r["wall_s"]]
        cells += [r.get(m, float("nan")) for m in metric_names]
        lines.append("  ".join(f"{c:>14.4g}" if isinstance(c, float) else f"{c!s:>14s}" for c in cells))
    return "\n".join(lines)


def _plot(scene, rows, metric_names, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    errs = [m for m in metric_names if m.endswith("_error_rel") or m.endswith("_rel") or m.endswith("_dx")]
    if not errs:
        return
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    styles = ["o-", "s--", "^:", "d-."]
    fig, ax = plt.subplots(figsize=(7, 5) if len(variants) > 1 else (6, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for im, m in enumerate(errs):
        for iv, v in enumerate(variants):
            rv = [r for r in rows if r["variant"] == v and m in r]
            if not rv:
                continue
            wall = [r["wall_s"] for r in rv]
            y = [max(abs(r[m]), 1e-16) for r in rv]
            label = m if len(variants) == 1 else f"{m} ({v})"
            ax.loglog(wall, y, styles[iv % len(styles)], color=colours[im % len(colours)],
                      label=label if iv == 0 or len(errs) <= 6 else None)
            for r, x_, y_ in zip(rv, wall, y):
                ax.annotate(f"{r['value']}", (x_, y_), fontsize=7, textcoords="offset points", xytext=(3, 3))
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("error")
    title = f"{scene.name}: error against run time ({scene.report_param} labelled)"
    if len(variants) > 1:
        title += "\n" + ", ".join(f"{v}: {styles[i % len(styles)]}" for i, v in enumerate(variants))
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, ncol=2 if len(errs) * len(variants) > 8 else 1)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
