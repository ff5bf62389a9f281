"""The episode report as one static web page: ``OUT/index.html`` from a run's output directory.

Built from what ``executive run --out OUT`` writes: ``summary.json``, the tree's status log
``tree_log.jsonl``, and per step ``steps/plan_NNN.json`` (the scene a plan was made for and the
plan) and ``steps/grasp_NNN.json`` (the grasp and its result); a robot plugin's pictures
``steps/step_NNN.png`` are shown beside their step when present.  The page needs no network: the
pictures are embedded, the stacking relation tree of each step is drawn as an SVG graph (an arrow
from supporter to supported, stable solid, weak dashed, targets ringed, as the paper's Fig. 7),
and the tree's timeline is an SVG of each action node's RUNNING spans.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

from .tree.builtins import CONTROLS, DECORATORS

__all__ = ["REPORT_FILE", "build_report", "embedded_image", "srt_svg", "timeline_svg"]

REPORT_FILE = "index.html"
# controls, decorators and subtrees: the timeline shows the leaves, where the work happens
_INNER_NODES = frozenset(node.node_id() for node in (*CONTROLS, *DECORATORS))
_STATUS_COLOURS = {"SUCCESS": "#2e7d32", "FAILURE": "#c62828", "RUNNING": "#1565c0"}


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _levels(objects: list[dict], relations: list[dict]) -> dict[int, int]:
    """Height of each object in the SRT: 0 on the table, else one above its highest supporter."""
    parents: dict[int, list[int]] = {o["id"]: [] for o in objects}
    for r in relations:
        if r["child"] in parents and r["parent"] in parents:
            parents[r["child"]].append(r["parent"])
    level: dict[int, int] = {}

    def height(i: int, seen: tuple = ()) -> int:
        if i not in level:
            above = [p for p in parents[i] if p not in seen]  # a cycle (uncertain relations) is cut
            level[i] = 0 if not above else 1 + max(height(p, seen + (i,)) for p in above)
        return level[i]

    for o in objects:
        height(o["id"])
    return level


def srt_svg(scene: dict, targets: set[int] | None = None, grasped: int | None = None) -> str:
    """The scene's stacking relation tree as an SVG graph: objects bottom-up by support height."""
    objects, relations = scene.get("objects", []), scene.get("relations", [])
    if not objects:
        return '<p class="empty">no object in sight</p>'
    targets = targets or set()
    level = _levels(objects, relations)
    rows: dict[int, list[int]] = {}
    for o in objects:
        rows.setdefault(level[o["id"]], []).append(o["id"])
    width, row_h, box_w, box_h = max(160 * max(len(r) for r in rows.values()), 320), 70, 120, 30
    height = row_h * len(rows) + 20
    place = {}
    for lvl, ids in rows.items():
        for k, i in enumerate(ids):
            place[i] = ((k + 0.5) * width / len(ids), height - 30 - lvl * row_h)
    probs = (scene.get("pair_probs") or {}).get("probs")
    index = {o["id"]: k for k, o in enumerate(objects)}
    parts = [f'<svg class="srt" width="{width}" height="{height}" viewBox="0 0 {width} {height}" '
             'xmlns="http://www.w3.org/2000/svg">',
             '<defs><marker id="arrow" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" markerHeight="7" '
             'orient="auto-start-reverse"><path d="M 0 0 L 10 5 L 0 10 z" fill="#444"/></marker></defs>']
    for r in relations:
        if r["parent"] not in place or r["child"] not in place:
            continue
        (x1, y1), (x2, y2) = place[r["parent"]], place[r["child"]]
        dash = "" if r["kind"] == "stable" else ' stroke-dasharray="6 4"'
        parts.append(f'<line x1="{x1:.0f}" y1="{y1 - box_h / 2:.0f}" x2="{x2:.0f}" y2="{y2 + box_h / 2 + 2:.0f}" '
                     f'stroke="#444" stroke-width="2"{dash} marker-end="url(#arrow)"/>')
        label = r["kind"]
        if probs is not None:
            # P(parent is the natural / ordinary parent of child), the class the relation reads
            k = 2 if r["kind"] == "stable" else 0
            label += f" {probs[index[r['parent']]][index[r['child']]][k]:.2f}"
        parts.append(f'<text x="{(x1 + x2) / 2 + 4:.0f}" y="{(y1 + y2) / 2:.0f}" class="edge">{html.escape(label)}</text>')
    for o in objects:
        x, y = place[o["id"]]
        ring = ' stroke="#e65100" stroke-width="4"' if o["id"] in targets else ' stroke="#555" stroke-width="1.5"'
        fill = "#fff3c4" if o["id"] == grasped else "#ffffff"
        parts.append(f'<rect x="{x - box_w / 2:.0f}" y="{y - box_h / 2:.0f}" width="{box_w}" height="{box_h}" rx="8" '
                     f'fill="{fill}"{ring}/>')
        parts.append(f'<text x="{x:.0f}" y="{y + 5:.0f}" text-anchor="middle">{o["id"]}: {html.escape(o["category"])}</text>')
    parts.append("</svg>")
    return "".join(parts)


def timeline_svg(events: list[dict], width: int = 900) -> str:
    """Each action and condition node's RUNNING spans and end statuses over the run's wall time."""
    events = [e for e in events if "to" in e and e.get("id") not in _INNER_NODES]  # not the outage lines
    if not events:
        return '<p class="empty">no tree log</p>'
    end = max(e["t"] for e in events) or 1.0
    nodes = list(dict.fromkeys(e["node"] for e in events))
    label_w, row_h = 170, 18
    height = row_h * len(nodes) + 24
    scale = (width - label_w - 10) / end
    parts = [f'<svg class="timeline" width="{width}" height="{height}" xmlns="http://www.w3.org/2000/svg">']
    started: dict[str, float] = {}
    for k, node in enumerate(nodes):
        parts.append(f'<text x="0" y="{k * row_h + 13}" class="node">{html.escape(node[:24])}</text>')
    for e in events:
        row = nodes.index(e["node"])
        x = label_w + e["t"] * scale
        if e["to"] == "RUNNING":
            started[e["node"]] = e["t"]
        elif e["to"] in ("SUCCESS", "FAILURE"):
            begin = started.pop(e["node"], e["t"])
            x0 = label_w + begin * scale
            parts.append(f'<rect x="{x0:.1f}" y="{row * row_h + 3}" width="{max(x - x0, 2):.1f}" height="{row_h - 6}" '
                         f'fill="{_STATUS_COLOURS[e["to"]]}"><title>{html.escape(e["node"])} {e["to"]} at {e["t"]:.2f} s'
                         f'</title></rect>')
    parts.append(f'<text x="{label_w}" y="{height - 4}" class="axis">0 s</text>'
                 f'<text x="{width - 60}" y="{height - 4}" class="axis">{end:.1f} s</text></svg>')
    return "".join(parts)


def embedded_image(path: Path) -> str:
    """An ``<img>`` holding the PNG at ``path`` itself, so the page needs no other file."""
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(path.name)}">'


def _chain(plan: dict) -> str:
    steps = plan.get("chain", [])
    if not steps:
        return "<p>nothing left to do (the report action)</p>"
    items = "".join(f"<li>object {s['object']} &rarr; {html.escape(s['destination'])}"
                    + (f" (carrying {', '.join(map(str, s['carries']))})" if s.get("carries") else "") + "</li>"
                    for s in steps)
    return f"<ol>{items}</ol>"


def _result(record: dict | None) -> str:
    if record is None:
        return ""
    result = record.get("result", {})
    ok = result.get("success")
    text = "success" if ok else f"failed: {result.get('failure_reason') or 'no reason given'}"
    moved = ", ".join(result.get("moved", [])) or "nothing"
    return (f'<p class="{"ok" if ok else "bad"}">grasp of object {record.get("object")} &rarr; '
            f'{html.escape(str(record.get("destination")))}: {html.escape(text)} '
            f'({result.get("duration_s", 0):.1f} s; moved: {html.escape(moved)})</p>')


_STYLE = """body{font-family:sans-serif;margin:1.5em;max-width:1400px}table{border-collapse:collapse}
td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}.step{border-top:2px solid #888;margin-top:1.2em;
padding-top:.6em;display:flex;gap:1.5em;flex-wrap:wrap}.step img{max-width:640px;border:1px solid #ccc}
text{font-size:13px}text.edge{font-size:11px;fill:#555}text.axis,text.node{font-size:11px}.ok{color:#2e7d32}
.bad{color:#c62828}.empty{color:#888}"""


def build_report(out: str | Path) -> Path:
    """Write ``OUT/index.html`` from a run's output directory; returns its path."""
    out = Path(out)
    if not out.is_dir():
        raise FileNotFoundError(f"{out} is not a run's output directory")
    summary = _read_json(out / "summary.json") or {}
    events = []
    log = out / "tree_log.jsonl"
    if log.is_file():
        events = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    steps_dir = out / "steps"
    plans = sorted(steps_dir.glob("plan_*.json"))
    # a plan's grasps (a failed grasp may be retried from the same plan); the robot numbers its
    # pictures by grasp
    grasps: dict[int, list[tuple[int, dict]]] = {}
    for path in sorted(steps_dir.glob("grasp_*.json")):
        record = _read_json(path) or {}
        grasps.setdefault(int(record.get("plan", 0)), []).append((int(path.stem.split("_")[1]), record))
    pictures = {int(p.stem.split("_")[1]): p for p in steps_dir.glob("step_*.png")}
    rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>"
                   for k, v in summary.items() if not isinstance(v, (dict, list)))
    failures = "".join(f"<li>{html.escape(str(f))}</li>" for f in summary.get("failures", []))
    body = [f"<h1>Run report: {html.escape(str(summary.get('tree', out.name)))}</h1>",
            f"<table>{rows}</table>"]
    if summary.get("privileged_plugins"):
        body.append(f"<p><b>Privileged plugins</b> (read the simulator's ground truth): "
                    f"{html.escape(', '.join(summary['privileged_plugins']))}</p>")
    if failures:
        body.append(f"<h2>Failures, in order</h2><ol>{failures}</ol>")
    outages = "".join(f"<li>{html.escape(str(o.get('kind')))} node {html.escape(str(o.get('node')))}: gone at "
                      f"{o.get('lost_s')} s, " + (f"back at {o['back_s']} s" if o.get("back_s") is not None
                                                   else "not back") + "</li>" for o in summary.get("outages", []))
    if outages:
        body.append(f"<h2>Plugin node outages</h2><ol>{outages}</ol>")
    body.append("<h2>Tree timeline</h2>" + timeline_svg(events))
    body.append("<h2>Steps</h2>")
    for k, path in enumerate(plans, start=1):
        record = _read_json(path) or {}
        plan, scene = record.get("plan", {}), record.get("scene", {})
        first = (plan.get("chain") or [{}])[0].get("object")
        done = grasps.get(k, [])
        cells = [f"<div><h3>step {k}</h3>" + srt_svg(scene, set(plan.get("targets", [])), first)
                 + "<p>remaining chain:</p>" + _chain(plan) + "".join(_result(r) for _, r in done) + "</div>"]
        cells += ["<div>" + embedded_image(pictures[n]) + "</div>" for n, _ in done if n in pictures]
        body.append(f'<section class="step">{"".join(cells)}</section>')
    if not plans:
        body.append('<p class="empty">no step was planned</p>')
    # the page reports in its title whether every picture loaded (the browser test reads it)
    script = ("<script>window.addEventListener('load',function(){var i=document.images,n=0;"
              "for(var k=0;k<i.length;k++){if(i[k].complete&&i[k].naturalWidth>0)n++;}"
              "document.title='images '+n+'/'+i.length+' loaded';});</script>")
    page = (f"<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>run report</title><style>{_STYLE}</style>"
            f"{script}</head><body>{''.join(body)}</body></html>\n")
    path = out / REPORT_FILE
    path.write_text(page)
    return path
