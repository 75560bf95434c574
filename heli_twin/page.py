"""The HTML pages a person opens: ``index.html`` of a run of ``all`` and of a campaign.

One file each, written beside the artifacts it shows: videos, plots and posters are linked by
relative paths, the style and the script are inline, so the page opens from ``file://`` or from a
zip on a machine without a network (no server, no build step, no download at view time).

* :func:`run_page`: per experiment the controllers' videos side by side (HTML5 ``<video>``, with
  poster frames), the paper-style plot, the metrics of every controller in one table (the numbers
  of ``metrics.json``, each cell's exact value in ``data-value``), the claims rows of that
  experiment with their target and a pass/fail mark, the EMPC law's region count, offline time
  and partition slice, and the run's provenance.
* :func:`campaign_page`: the campaign's summary, its figures and every result row in a table that
  sorts by a click on a header and filters by scenario, controller, status (and design).
"""

from __future__ import annotations

import csv
import hashlib
import html
import json
import platform
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

from controllers.errors import ArtifactError

PAGE_NAME = "index.html"
RUN_INFO_FORMAT = "heli-twin.run/1"
VERSIONS = ("heli-twin", "mujoco", "numpy", "scipy", "proxsuite", "qpsolvers", "matplotlib", "dask")
#: the columns a campaign table can be filtered by (those the campaign has)
FILTERS = ("scenario", "controller", "design", "status")

STYLE = """
body{font:14px/1.4 system-ui,sans-serif;margin:0 auto;max-width:1400px;padding:0 16px;color:#222}
h1{font-size:22px} h2{font-size:18px;border-top:1px solid #ccc;padding-top:12px}
table{border-collapse:collapse;margin:8px 0} th,td{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#f3f3f3;cursor:pointer;position:sticky;top:0} td:first-child,th:first-child{text-align:left}
.pass{color:#070;font-weight:600} .fail{color:#b00;font-weight:600}
.videos{display:flex;gap:12px;align-items:flex-start} .videos figure{flex:1 1 0;max-width:640px}
.videos video{width:100%} button{margin-top:24px} figure{margin:0} figcaption{font-weight:600}
td.text{text-align:left}
video,img{max-width:100%} .plot{max-width:900px} .slice{max-width:520px}
.scroll{overflow:auto;max-height:70vh} pre{background:#f7f7f7;padding:8px;overflow:auto}
nav a{margin-right:12px} .meta td{text-align:left}
"""

#: sort any table by a click on its header (numbers as numbers); filter a table by selects
SCRIPT = """
function cellValue(td){const v=td.dataset.value!==undefined?td.dataset.value:td.textContent;
  const n=parseFloat(v);return isNaN(n)||!/^\\s*-?[\\d.]/.test(v)?v.toLowerCase():n;}
function sortBy(th){const table=th.closest('table'),body=table.tBodies[0];const k=th.cellIndex;
  const asc=th.dataset.order!=='asc';th.dataset.order=asc?'asc':'desc';
  const rows=Array.from(body.rows);rows.sort((a,b)=>{const x=cellValue(a.cells[k]),y=cellValue(b.cells[k]);
    if(typeof x!==typeof y)return (typeof x==='number'?-1:1)*(asc?1:-1);return (x<y?-1:x>y?1:0)*(asc?1:-1);});
  rows.forEach(r=>body.appendChild(r));}
document.querySelectorAll('th').forEach(th=>th.addEventListener('click',()=>sortBy(th)));
function applyFilters(){const table=document.getElementById('results');if(!table)return;
  const sel=Array.from(document.querySelectorAll('select.filter'));let shown=0;
  const head=Array.from(table.tHead.rows[0].cells).map(c=>c.dataset.col);
  for(const r of table.tBodies[0].rows){let ok=true;for(const s of sel){if(s.value==='')continue;
      if(r.cells[head.indexOf(s.dataset.col)].textContent!==s.value)ok=false;}
    r.style.display=ok?'':'none';shown+=ok;}
  document.getElementById('shown').textContent=shown;}
document.querySelectorAll('select.filter').forEach(s=>s.addEventListener('change',applyFilters));
function playAll(btn){btn.parentElement.querySelectorAll('video').forEach(v=>{v.currentTime=0;v.play();});}
"""


def _e(value) -> str:
    return html.escape(str(value), quote=True)


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def provenance(rig: str, params_file: str | None = None, **extra) -> dict:
    """Where a run comes from: the rig (profile or ``--params`` file, with the file's sha256), the
    versions of the packages that made it, the machine, the date (UTC) and the command line."""
    info = {"format": RUN_INFO_FORMAT, "rig": rig, "params_file": params_file, "params_sha256": None,
            "date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
            "command": "python -m heli_twin.run " + " ".join(sys.argv[1:]),
            "python": platform.python_version(), "machine": f"{platform.system()} {platform.machine()}",
            "versions": {name: _version(name) for name in VERSIONS}, **extra}
    if params_file:
        info["params_sha256"] = hashlib.sha256(Path(params_file).read_bytes()).hexdigest()
    return info


def _document(title: str, body: list[str]) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width\"><title>{_e(title)}</title>"
            f"<style>{STYLE}</style></head><body>\n" + "\n".join(body)
            + f"\n<script>{SCRIPT}</script></body></html>\n")


def _write(folder: Path, text: str) -> Path:
    path = Path(folder) / PAGE_NAME
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ArtifactError(f"cannot write the page to {path}: {exc.strerror or exc}") from None
    return path


def _provenance_table(info: dict) -> str:
    rows = [("rig", info["rig"] + (f" ({info['params_file']}, sha256 {info['params_sha256'][:16]})"
                                   if info.get("params_file") else "")),
            *((k, info[k]) for k in ("plant", "date_utc", "command", "python", "machine") if k in info),
            ("versions", ", ".join(f"{k} {v}" for k, v in info["versions"].items()))]
    return ("<table class=\"meta\" id=\"provenance\">" + "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>"
                                                           for k, v in rows) + "</table>")


def _num(value, digits: int = 2) -> str:
    """A metric cell: the rounded number shown, its exact value in ``data-value``."""
    if value is None:
        return "<td data-value=\"\">never</td>"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"<td>{_e(value)}</td>"
    text = f"{value:d}" if isinstance(value, int) else f"{value:.{digits}f}"
    return f"<td data-value=\"{value!r}\">{text}</td>"


#: (header, path in one run's metrics); the page's metrics table has one column each
METRIC_COLUMNS = (
    ("eps overshoot [deg]", ("axes", "elevation", "overshoot_deg")),
    ("eps 2 % settling [s]", ("axes", "elevation", "settling_time_s")),
    ("eps max offset [deg]", ("axes", "elevation", "max_offset_deg")),
    ("lambda overshoot [deg]", ("axes", "travel", "overshoot_deg")),
    ("lambda 2 % settling [s]", ("axes", "travel", "settling_time_s")),
    ("lambda max offset [deg]", ("axes", "travel", "max_offset_deg")),
    ("p max offset [deg]", ("axes", "pitch", "max_offset_deg")),
    ("|u| peak [V]", ("u_peak_abs_V",)),
    ("clipped samples", ("clip_count",)),
    ("bound violations", ("constraint_violations",)),
    ("outside the partition", ("outside_count",)),
    ("controller call median [us]", ("controller_time_us", "median")),
    ("controller call p99 [us]", ("controller_time_us", "p99")),
)


def metric(run: dict, path: tuple[str, ...]):
    """The value at ``path`` in one run's metrics (None where the run has none)."""
    value: Any = run
    for key in path:
        value = value.get(key) if isinstance(value, dict) else None
    return value


def _metrics_table(name: str, runs: list[dict]) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h, _ in METRIC_COLUMNS)
    rows = []
    for run in runs:
        cells = "".join(_num(metric(run, path)) for _, path in METRIC_COLUMNS)
        ctrl = run["controller"]
        rows.append(f"<tr data-controller=\"{_e(ctrl)}\"><td>{_e(ctrl.upper())}</td>{cells}</tr>")
    return (f"<table class=\"metrics\" data-scenario=\"{_e(name)}\"><thead><tr><th>controller</th>{head}"
            f"</tr></thead><tbody>{''.join(rows)}</tbody></table>")


def _claims_table(verdicts: list[dict], controllers: list[str], scenario: bool = False) -> str:
    if not verdicts:
        return ""
    head = "".join(f"<th>{_e(c.upper())}</th>" for c in controllers)
    rows = []
    for v in verdicts:
        cells = []
        for c in controllers:
            value, ok = v["values"].get(c, (None, False))
            mark = "<span class=\"pass\">pass</span>" if ok else "<span class=\"fail\">fail</span>"
            cells.append(f"<td data-value=\"{'' if value is None else repr(value)}\">"
                         f"{'never' if value is None else f'{value:.2f}'} {mark}</td>")
        where = f"<td><a href=\"#{_e(v['scenario'])}\">{_e(v['scenario'])}</a></td>" if scenario else ""
        rows.append(f"<tr>{where}<td class=\"text\">{_e(v['measure'])}</td>"
                    f"<td data-value=\"{v['target']!r}\">&le; {v['target']:g}</td>{''.join(cells)}</tr>")
    first = "<th>experiment</th>" if scenario else ""
    return (f"<table class=\"claims\"><thead><tr>{first}<th>claim</th><th>target</th>{head}</tr></thead>"
            f"<tbody>{''.join(rows)}</tbody></table>")


def _law_block(law: dict | None) -> str:
    if not law:
        return ""
    cached = " (read from the cache; the time is the original solve's)" if law["from_cache"] else ""
    offline = "unknown" if law["offline_s"] is None else f"{law['offline_s']:.2f} s"
    n = law["regions"]
    text = (f"<p class=\"law\">EMPC law: <b data-value=\"{n}\" class=\"regions\">{n}</b> regions, solved "
            f"offline in <b>{offline}</b>{cached}; problem digest "
            f"<code>{_e(law['digest'])}</code>.</p>")
    if law.get("slice"):
        text += (f"<figure><img class=\"slice\" src=\"{_e(law['slice'])}\" alt=\"partition slice\">"
                 f"<figcaption>partition slice ({_e(law['dims'])}, the other parameters at the box "
                 f"centre)</figcaption></figure>")
    return text


def _videos(name: str, controllers: list[str], videos: dict[str, str], posters: dict[str, str]) -> str:
    if not videos:
        return "<p>No videos in this run (<code>--no-video</code>).</p>"
    figs = []
    for c in controllers:
        if c not in videos:
            continue
        poster = f" poster=\"{_e(posters[c])}\"" if c in posters else ""
        figs.append(f"<figure><figcaption>{_e(c.upper())}</figcaption><video src=\"{_e(videos[c])}\"{poster} "
                    f"controls muted preload=\"metadata\" playsinline data-controller=\"{_e(c)}\" "
                    f"data-scenario=\"{_e(name)}\"></video></figure>")
    return (f"<div class=\"videos\">{''.join(figs)}<button type=\"button\" onclick=\"playAll(this)\">"
            "play both from the start</button></div>")


def run_page(folder: str | Path, metrics: list[dict], *, scenarios: dict[str, str], controllers: list[str],
             verdicts: list[dict], laws: dict[str, dict], info: dict, video_ext: str | None) -> Path:
    """Write ``folder/index.html`` for a run of ``all``; returns its path.

    ``metrics``: the list ``metrics.json`` holds; ``scenarios``: name -> description, in page order;
    ``verdicts``: the claims rows (:func:`heli_twin.claims.verdicts`); ``laws``: scenario -> the
    EMPC law's regions, offline time, digest and slice image; ``video_ext``: ".mp4"/".gif", or None
    when the run rendered no videos."""
    folder = Path(folder)
    by_scenario: dict[str, list[dict]] = {}
    for run in metrics:
        by_scenario.setdefault(run["scenario"], []).append(run)
    title = f"heli-twin: {info['rig']} rig, {len(metrics)} runs"
    held = all(ok for v in verdicts for c, (_, ok) in v["values"].items() if c == "empc")
    verdict = "Every claims target holds for EMPC" if held else "Some claims targets are missed"
    targets = "paper" if info.get("profile") == "paper" else "lab"
    body = [f"<h1>{_e(title)}</h1>",
            "<nav>" + "".join(f"<a href=\"#{_e(n)}\">{_e(n)}</a>" for n in scenarios if n in by_scenario)
            + "</nav>",
            f"<p id=\"verdict\">{verdict} in this run (the {targets} profile's targets of the README's "
            "claims table).</p>"]
    if info.get("duration_s") is not None:
        body.append(f"<p class=\"fail\">Every run was cut to {info['duration_s']:g} s "
                    "(<code>--duration</code>): the claims are defined over each scenario's full length.</p>")
    versions = info["versions"]
    body += [f"<p>{_e(info.get('plant', ''))} plant, {_e(info['date_utc'])}, heli-twin "
             f"{_e(versions['heli-twin'])}, mujoco {_e(versions['mujoco'])} "
             "(<a href=\"#provenance\">provenance</a>)</p>",
             _claims_table(verdicts, controllers, scenario=True)]
    for name, description in scenarios.items():
        runs = by_scenario.get(name)
        if not runs:
            continue
        videos, posters = {}, {}
        for c in controllers:
            if video_ext and (folder / f"{name}_{c}{video_ext}").exists():
                videos[c] = f"{name}_{c}{video_ext}"
            if (folder / "posters" / "runs" / f"{name}_{c}.png").exists():
                posters[c] = f"posters/runs/{name}_{c}.png"
        body += [f"<section id=\"{_e(name)}\"><h2>{_e(name)}</h2><p>{_e(description)}</p>",
                 _videos(name, controllers, videos, posters),
                 f"<img class=\"plot\" src=\"{_e(name)}.png\" alt=\"{_e(name)} plot\">" if
                 (folder / f"{name}.png").exists() else "",
                 _metrics_table(name, runs),
                 _claims_table([v for v in verdicts if v["scenario"] == name], controllers),
                 _law_block(laws.get(name)), "</section>"]
    body += ["<h2>provenance</h2>", _provenance_table(info)]
    return _write(folder, _document(title, body))


def _options(rows: list[dict], col: str) -> str:
    values = sorted({str(r.get(col, "")) for r in rows})
    return "".join(f"<option value=\"{_e(v)}\">{_e(v)}</option>" for v in values)


def campaign_page(folder: str | Path, *, name: str, table_text: str, summary: dict, figures: list,
                  info: dict, results_csv: str = "results.csv") -> Path:
    """Write ``folder/index.html`` for a campaign: its summary table, figures and every row of
    ``results_csv`` (sortable, filterable); returns its path."""
    folder = Path(folder)
    try:
        with open(folder / results_csv, newline="") as f:
            reader = csv.DictReader(f)
            columns = list(reader.fieldnames or [])
            rows = list(reader)
    except OSError as exc:
        raise ArtifactError(f"cannot read the campaign's results {folder / results_csv}: "
                            f"{exc.strerror or exc}") from None
    filters = [c for c in FILTERS if c in columns]
    selects = "".join(f"<label>{_e(c)} <select class=\"filter\" data-col=\"{_e(c)}\"><option value=\"\">all"
                      f"</option>{_options(rows, c)}</select></label> " for c in filters)
    head = "".join(f"<th data-col=\"{_e(c)}\">{_e(c)}</th>" for c in columns)
    body_rows = "".join("<tr>" + "".join(f"<td>{_e(r.get(c, ''))}</td>" for c in columns) + "</tr>"
                        for r in rows)
    figs = "".join(f"<figure><img class=\"plot\" src=\"{_e(Path(p).name)}\" alt=\"{_e(Path(p).stem)}\">"
                   "</figure>" for p in figures)
    opts = json.dumps(summary.get("options", {}), default=str)
    title = f"heli-twin campaign {name}: {summary.get('cases', '?')} cases, {len(rows)} rows"
    body = [f"<h1>{_e(title)}</h1>", _provenance_table(info),
            f"<p>options: <code>{_e(opts)}</code></p>",
            "<h2>summary</h2>", f"<pre id=\"summary\">{_e(table_text)}</pre>", figs,
            "<h2>results</h2>",
            f"<p>{selects} showing <b id=\"shown\">{len(rows)}</b> of <b id=\"total\">{len(rows)}</b> rows "
            f"(<a href=\"{_e(results_csv)}\">{_e(results_csv)}</a>; click a header to sort)</p>",
            f"<div class=\"scroll\"><table id=\"results\"><thead><tr>{head}</tr></thead>"
            f"<tbody>{body_rows}</tbody></table></div>"]
    return _write(folder, _document(title, body))
