"""The animation as one self-contained web page (`fpm render SCENE -o page.html`).

`PageRecorder` keeps the frames of a run (true positions, rod forces, reactions); `write_page`
turns them into one HTML file with no network: the data inline as
`<script type="application/json" id="fpm-frames">` (format `fpm-frames/1`, positions as drawn,
see docs/pictures.md), the drawing options in a second JSON block (`fpm-view`), and a small
script that draws on a canvas with the same rules as the frames: the display scale of
`render.frame.display_scale`, the colour map and scale of render/frame.py and render/scale.py,
loads green, reactions purple, yielded rods with an orange halo. Text from the scene reaches the
page only as JSON (with `<`, `>` and `&` written as \\u escapes, so no `</script>` can close the
block) and is put into the page with `textContent`, never as markup.
"""
from __future__ import annotations

import html
import json
import math
import os
import tempfile

import numpy as np

MAX_NUMBERS = 3_000_000      # positions + forces kept in a page (~20 MB); above, every k-th frame


class PageRecorder:
    """The frames of a run for the page: true positions, rod forces and reactions, in float32
    above 20,000 rods + particles. `stride` keeps every stride-th offered frame (a large model)."""

    def __init__(self, model, n_frames):
        self.model = model
        per = model.n_particles * model.dim + model.n_rods + int(model.support.any(axis=1).sum()) * model.dim
        self.stride = max(1, math.ceil(n_frames * max(per, 1) / MAX_NUMBERS))
        self.offered = 0
        self.frames = []        # (t, x, rod_force, reaction at supports, v)
        self.plastic = []       # per frame: the rods with a plastic strain (have yielded)
        self.dtype = np.float32 if model.n_rods + model.n_particles > 20000 else np.float64

    def add(self, state, derived, t, last=False):
        self.offered += 1
        if not last and (self.offered - 1) % self.stride:
            return
        if self.frames and self.frames[-1][0] == t:
            return
        m, dt = self.model, self.dtype
        sup = m.support.any(axis=1)
        self.frames.append((float(t), (np.asarray(state.x) - m.x0).astype(dt),
                            np.asarray(derived["rod_force"]).astype(dt),
                            np.asarray(derived["reaction"])[sup].astype(dt),
                            np.asarray(state.v).astype(dt)))
        self.plastic.append(np.flatnonzero(np.asarray(state.eps_p) != 0))


def _decimals(size):
    """Decimal places that keep ~1e-6 of `size`."""
    return int(max(0, min(12, 6 - math.floor(math.log10(max(size, 1e-12))))))


def page_data(model, view, rec, fmax, cam3d=None):
    """(frames, view) dictionaries of the page: the `fpm-frames/1` block and the drawing options."""
    from render.frame import UNITS, arrow_reach, drawn_positions, display_scale, show_node_ids, structural_mask
    from render.scale import yield_marks
    m = rec.model
    U = [u for _, u, _, _, _ in rec.frames]
    scale, note = display_scale(m, view.scale, U)
    size = float(max(np.ptp(m.x0, axis=0).max(), 1e-9)) if m.n_particles else 1.0
    dec = _decimals(size)
    times = [round(t, 9) for t, *_ in rec.frames]
    X = [drawn_positions(m, m.x0 + u, scale) for u in U]
    parts = {pid: np.round(np.array([x[i] for x in X]), dec).tolist() for i, pid in enumerate(m.particle_ids)}
    fdec = _decimals(max(fmax, 1e-9))
    rods = {}
    for r, rid in enumerate(m.rod_ids):
        a, b = m.rod_nodes[r]
        rods[rid] = {"nodes": [m.particle_ids[a], m.particle_ids[b]],
                     "force": np.round(np.array([f[r] for _, _, f, _, _ in rec.frames], float), fdec).tolist()}
    frames = {"format": "fpm-frames/1", "times": times, "particles": parts, "rods": rods,
              "display_scale": float(scale)}
    sup = np.flatnonzero(m.support.any(axis=1))
    reactions = {m.particle_ids[i]: np.round(np.array([R[k] for *_, R, _ in rec.frames], float), fdec).tolist()
                 for k, i in enumerate(sup)}
    loads, moving = [], []
    for t in times:
        F = m.external_force(t, with_gravity=False)
        if m.n_moving:
            F = F - m.moving_force(t)
        loads.append({m.particle_ids[i]: np.round(F[i], fdec).tolist() for i in np.flatnonzero(np.abs(F).sum(axis=1) > 0)})
        mv = []
        for k in range(m.n_moving):
            at = m.moving_position(k, t)
            if at is not None:
                a, b, w = at
                mv.append([m.particle_ids[a], m.particle_ids[b], round(float(w), 6),
                           np.round(m.move_force[k] * m.moving_factor(t)[k], fdec).tolist()])
        moving.append(mv)
    from engine.model.model import buckled, yielded
    halos = []    # per frame: [[rod, 1 has yielded | 2 yielding | 3 buckled], ...] (the frames' rule)
    for (_, _, f, _, _), plastic in zip(rec.frames, rec.plastic):
        f = np.asarray(f, float)
        yl, bk = yielded(m, f), buckled(m, f)
        code = np.zeros(m.n_rods, int)
        code[plastic] = 1
        code[yl] = 2
        code[bk] = 3
        halos.append([[int(r), int(code[r])] for r in np.flatnonzero(code)])
    disc_ids = [i for i in range(m.n_particles) if m.radius[i] > 0]
    speeds = {}
    if 0 < len(disc_ids) <= 30:
        speeds = {m.particle_ids[i]: np.round([float(np.linalg.norm(v[i])) for *_, v in rec.frames], 4).tolist()
                  for i in disc_ids}
    walls = dict(m.walls or {})
    unit = view.force_unit
    v = {
        "title": view.title or m.name, "description": getattr(view, "description", ""),
        "dim": int(m.dim), "width": int(view.width), "height": int(view.height),
        "force_unit": unit, "unit_factor": UNITS[unit], "fmax": float(fmax),
        "yield_marks": [float(y) for y in yield_marks(m, fmax)],
        "rest": {pid: np.round(m.x0[i], dec).tolist() for i, pid in enumerate(m.particle_ids)},
        "structural": [m.particle_ids[i] for i in np.flatnonzero(structural_mask(m))],
        "radius": {m.particle_ids[i]: float(m.radius[i]) for i in disc_ids},
        "support": {m.particle_ids[i]: [bool(c) for c in m.support[i]] for i in sup},
        "reactions": reactions, "loads": loads, "moving": moving, "speeds": speeds, "halos": halos,
        "box": [float(c) for c in walls["box"]] if walls.get("box") else None,
        "ground": float(walls["ground"]) if walls.get("ground") is not None else None,
        "ghost": bool(view.ghost and scale != 1.0 and m.n_rods),
        "labels": bool(view.labels), "fps": int(getattr(view, "fps", 20) or 20),
        "scale_note": note or "",
        "frames_note": (f"every {rec.stride}th frame of the run (a large model)" if rec.stride > 1 else ""),
        "camera": dict(cam3d) if cam3d else None,
        "arrow_reach": list(arrow_reach(m)) if m.dim == 2 else [1.0, 1.0],
        "node_ids": bool(show_node_ids(m, view) if m.dim == 2 else
                         (view.node_ids if view.node_ids is not None else show_node_ids(m, view) and m.n_particles <= 12)),
    }
    return frames, v


def script_json(obj):
    """JSON safe inside a <script> block: no '<', '>' or '&' (so no '</script>' nor '<!--')."""
    text = json.dumps(obj, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026") \
        .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")


def write_page(path, model, view, rec, fmax, cam3d=None):
    """Write the page atomically (a temp file renamed into place: nothing half written)."""
    frames, v = page_data(model, view, rec, fmax, cam3d)
    doc = (TEMPLATE.replace("%TITLE%", html.escape(str(v["title"]), quote=True))
           .replace("%W%", str(v["width"])).replace("%H%", str(v["height"]))
           .replace("%SCRIPT%", SCRIPT))
    doc = doc.replace("%FRAMES%", script_json(frames)).replace("%VIEW%", script_json(v))
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".fpm-page-", suffix=".html", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(doc)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return frames, v


TEMPLATE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>%TITLE%</title>
<style>
body{font:14px/1.35 system-ui,"DejaVu Sans",sans-serif;margin:12px;color:#222;background:#fff}
#fpm-title{font-size:17px;font-weight:600;margin:0 0 2px}
#fpm-desc{margin:0 0 6px;color:#555;white-space:pre-wrap}
#fpm-stage{position:relative;display:inline-block}
canvas{display:block;border:1px solid #ddd;touch-action:none}
#fpm-controls{display:flex;gap:10px;align-items:center;margin:6px 0;max-width:%W%px}
#fpm-slider{flex:1}
#fpm-time{font-variant-numeric:tabular-nums;min-width:8em}
#fpm-tip{position:absolute;pointer-events:none;background:rgba(255,255,240,.96);border:1px solid #888;
 padding:3px 6px;font-size:12px;white-space:pre;display:none}
#fpm-legend{max-width:%W%px;color:#444;font-size:12px;margin:4px 0}
#fpm-error{color:#a00;font-weight:600;white-space:pre-wrap}
</style></head>
<body>
<div id="fpm-title"></div><div id="fpm-desc"></div>
<div id="fpm-error" hidden></div>
<noscript><div>This page draws the animation with JavaScript: please enable it.</div></noscript>
<div id="fpm-stage"><canvas id="fpm-canvas" width="%W%" height="%H%"></canvas><div id="fpm-tip"></div></div>
<div id="fpm-controls"><button id="fpm-play" type="button">pause</button>
<input id="fpm-slider" type="range" min="0" max="0" value="0" step="1" aria-label="time">
<span id="fpm-time"></span></div>
<div id="fpm-legend"></div>
<script type="application/json" id="fpm-frames">%FRAMES%</script>
<script type="application/json" id="fpm-view">%VIEW%</script>
<script>%SCRIPT%</script>
</body></html>
"""

SCRIPT = r"""
(function () {
"use strict";
var errBox = document.getElementById("fpm-error");
function fail(e) {
  errBox.hidden = false;
  errBox.textContent = "This animation could not be shown: " + (e && e.message ? e.message : String(e));
  document.body.setAttribute("data-fpm-error", "true");
}
window.addEventListener("error", function (ev) { fail(ev.error || ev.message); });
try { main(); } catch (e) { fail(e); }

function main() {
  var D = JSON.parse(document.getElementById("fpm-frames").textContent);
  var V = JSON.parse(document.getElementById("fpm-view").textContent);
  if (D.format !== "fpm-frames/1") throw new Error("unknown data format " + D.format);
  var T = D.times, NF = T.length;
  if (!NF) throw new Error("the run has no frames");
  var ids = Object.keys(D.particles), rids = Object.keys(D.rods);
  var index = {}; ids.forEach(function (p, i) { index[p] = i; });
  var dim = V.dim, unit = V.force_unit, uf = V.unit_factor, fmax = V.fmax > 0 ? V.fmax : 1;
  var structural = {}; V.structural.forEach(function (p) { structural[p] = true; });
  var k = D.display_scale;
  document.getElementById("fpm-title").textContent = V.title;
  document.getElementById("fpm-desc").textContent = V.description || "";
  var cv = document.getElementById("fpm-canvas"), g = cv.getContext("2d");
  var W = cv.width, H = cv.height;
  var tip = document.getElementById("fpm-tip");
  var slider = document.getElementById("fpm-slider"), play = document.getElementById("fpm-play");
  var timeBox = document.getElementById("fpm-time");
  slider.max = String(NF - 1);
  var TS = Math.max(11, Math.round(Math.min(W, H) / 36)), FS = Math.max(10, TS - 2);
  var BAR = rids.length ? Math.round(TS * 7) : 0;
  var rect = [0, 0, W - BAR, H];
  // --- the view: 2D as is; 3D orthographic from azimuth / elevation (drag to orbit)
  var cam = V.camera || {azimuth: 30, elevation: 20};
  var az = +cam.azimuth || 0, el = +cam.elevation || 0;
  var centre = [0, 0, 0];
  if (dim === 3) {
    var lo = [1e300, 1e300, 1e300], hi = [-1e300, -1e300, -1e300];
    ids.forEach(function (p) { var r = V.rest[p]; for (var c = 0; c < 3; c++) { lo[c] = Math.min(lo[c], r[c]); hi[c] = Math.max(hi[c], r[c]); } });
    centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])];
  }
  var basis;
  function setBasis() {
    var a = az * Math.PI / 180, e = el * Math.PI / 180;
    var back = [Math.cos(e) * Math.cos(a), Math.cos(e) * Math.sin(a), Math.sin(e)];
    var right = [-Math.sin(a), Math.cos(a), 0];
    var up = [back[1] * right[2] - back[2] * right[1], back[2] * right[0] - back[0] * right[2], back[0] * right[1] - back[1] * right[0]];
    basis = [right, up, back];
  }
  setBasis();
  function proj(p) {       // model point -> view plane [m]
    if (dim !== 3) return [p[0], p[1]];
    var x = p[0] - centre[0], y = p[1] - centre[1], z = p[2] - centre[2];
    return [x * basis[0][0] + y * basis[0][1] + z * basis[0][2], x * basis[1][0] + y * basis[1][1] + z * basis[1][2]];
  }
  function vec(v) {
    if (dim !== 3) return [v[0], v[1]];
    return [v[0] * basis[0][0] + v[1] * basis[0][1] + v[2] * basis[0][2], v[0] * basis[1][0] + v[1] * basis[1][1] + v[2] * basis[1][2]];
  }
  function depth(p) {
    if (dim !== 3) return 0;
    return -((p[0] - centre[0]) * basis[2][0] + (p[1] - centre[1]) * basis[2][1] + (p[2] - centre[2]) * basis[2][2]);
  }
  var S = 1, OX = 0, OY = 0;
  function fit() {     // every drawn frame and the walls inside the drawing, room for the arrows
    var x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300, step = Math.max(1, Math.floor(NF / 40));
    function take(q) { x0 = Math.min(x0, q[0]); x1 = Math.max(x1, q[0]); y0 = Math.min(y0, q[1]); y1 = Math.max(y1, q[1]); }
    ids.forEach(function (p) {
      take(proj(V.rest[p]));
      var tr = D.particles[p];
      for (var f = 0; f < NF; f += step) take(proj(tr[f]));
      take(proj(tr[NF - 1]));
    });
    if (V.box) {
      var b = V.box, n = b.length / 2;
      if (n === 2) { take([b[0], b[1]]); take([b[2], b[3]]); }
      else for (var i = 0; i < 8; i++) take(proj([b[(i & 1) ? 3 : 0], b[(i & 2) ? 4 : 1], b[(i & 4) ? 5 : 2]]));
    }
    var rmax = 0; Object.keys(V.radius).forEach(function (p) { rmax = Math.max(rmax, V.radius[p]); });
    var size = Math.max(x1 - x0, y1 - y0, 1e-3), pad = 0.03 * size + rmax;
    x0 -= pad; y0 -= pad; x1 += pad; y1 += pad;
    var arrows = Object.keys(V.support).length || V.loads.some(function (l) { return Object.keys(l).length; });
    var rx = arrows ? 100 * V.arrow_reach[0] : 12, ry = arrows ? 100 * V.arrow_reach[1] : 12;
    rx = Math.min(rx, 0.2 * (rect[2] - rect[0])); ry = Math.min(ry, 0.2 * (rect[3] - rect[1]));
    var top = TS * 2.4, aw = rect[2] - rect[0] - 2 * rx, ah = rect[3] - top - 2 * ry;
    S = Math.min(aw / Math.max(x1 - x0, 1e-9), ah / Math.max(y1 - y0, 1e-9));
    OX = rect[0] + rx + aw / 2 - S * (x0 + x1) / 2;
    OY = top + ry + ah / 2 + S * (y0 + y1) / 2;
  }
  fit();
  function px(q) { return [OX + S * q[0], OY - S * q[1]]; }
  // --- colours: the frames' map (render/frame.py force_colour)
  var TEN = [214, 39, 40], COM = [31, 75, 214], NEU = [190, 190, 190];
  function colour(f) {
    var s = Math.max(-1, Math.min(1, f / fmax)), e = s > 0 ? TEN : COM, a = Math.pow(Math.abs(s), 0.8);
    return "rgb(" + [0, 1, 2].map(function (c) { return Math.round(NEU[c] + (e[c] - NEU[c]) * a); }).join(",") + ")";
  }
  function fmt(f) {        // the frames' rounding (render/frame.py format_force)
    var v = f / uf, a = Math.abs(v);
    if (a < 0.05 && unit !== "N") return "0.0";
    var s = a >= 100 ? v.toFixed(0) : a >= 10 ? v.toFixed(1) : a < 1 ? v.toFixed(2) : v.toFixed(1);
    return (v >= 0 ? "+" : "") + s;
  }
  function g3(v) { return Number(v).toPrecision(3).replace(/\.?0+e/, "e").replace(/(\.\d*?)0+$/, "$1").replace(/\.$/, ""); }
  var halo = V.halos.map(function (list) { var h = {}; list.forEach(function (q) { h[q[0]] = q[1]; }); return h; });
  var rindex = {}; rids.forEach(function (r, i) { rindex[r] = i; });
  function yielded(rid, f) { return halo[cur][rindex[rid]] || 0; }     // 2 yielding, 3 buckled
  var cur = 0, P = [], ends = [], tipKey = null;
  function arrow(tail, head, rgb, text, atTail) {
    var dx = head[0] - tail[0], dy = head[1] - tail[1], L = Math.hypot(dx, dy) || 1, ux = dx / L, uy = dy / L;
    g.strokeStyle = g.fillStyle = rgb; g.lineWidth = 2.5;
    g.beginPath(); g.moveTo(tail[0], tail[1]); g.lineTo(head[0] - 8 * ux, head[1] - 8 * uy); g.stroke();
    g.beginPath(); g.moveTo(head[0], head[1]); g.lineTo(head[0] - 11 * ux - 5 * uy, head[1] - 11 * uy + 5 * ux);
    g.lineTo(head[0] - 11 * ux + 5 * uy, head[1] - 11 * uy - 5 * ux); g.closePath(); g.fill();
    if (text) {          // beside the free end, inside the drawing, never over another text
      var q = atTail ? tail : head; g.font = FS + "px sans-serif";
      var w = g.measureText(text).width, x = q[0] + 4, y = q[1] + (atTail && uy < 0 ? FS : -4);
      x = Math.max(rect[0] + 2, Math.min(x, rect[2] - w - 2)); y = Math.max(TS * 2.4 + FS, Math.min(y, rect[3] - 3));
      var bx = [x - 1, y - FS, x + w + 1, y + 3];
      if (!overlaps(bx)) { boxes.push(bx); g.fillText(text, x, y); }
    }
  }
  var boxes = [];
  function overlaps(bx) { return boxes.some(function (q) { return bx[0] < q[2] && q[0] < bx[2] && bx[1] < q[3] && q[1] < bx[3]; }); }
  function drawArrows(list, rgb, pull, gap) {    // [(node px, F)]: length 28..70 px by magnitude
    var big = 0; list.forEach(function (a) { big = Math.max(big, a[2]); });
    // as the frames: more than 12 arrows of a kind, values on the 6 largest only
    var valued = list.map(function (a, i) { return i; }).sort(function (i, j) { return list[j][2] - list[i][2]; });
    valued = valued.slice(0, list.length > 12 ? 6 : list.length);
    list.forEach(function (a, i) {
      var d = vec(a[1]), n = Math.hypot(d[0], d[1]); if (!(a[2] > 0)) return;
      var ux = n > 1e-9 * a[2] ? d[0] / n : 0, uy = n > 1e-9 * a[2] ? -d[1] / n : 1;
      var L = 28 + 42 * a[2] / big, c = a[0], txt = valued.indexOf(i) >= 0 ? g3(a[2] / uf) + " " + unit : "";
      var pt = [[c[0] + ux * gap, c[1] + uy * gap], [c[0] + ux * (gap + L), c[1] + uy * (gap + L)]];
      var ps = [[c[0] - ux * (L + gap), c[1] - uy * (L + gap)], [c[0] - ux * gap, c[1] - uy * gap]];
      var cp = crossings(pt[0], pt[1], false), cs = crossings(ps[0], ps[1], true);
      // as the frames: the way that covers fewer rods; loads pull, reactions push on a tie
      var usePull = pull ? cp <= cs : cp < cs;
      if (usePull) arrow(pt[0], pt[1], rgb, txt);
      else arrow(ps[0], ps[1], rgb, txt, true);
    });
  }
  function norm(v) { return Math.hypot.apply(null, v); }
  function crossings(tail, head, nodeAtHead) {    // rods within 12 px of the arrow (render/frame.py's rule)
    var L = Math.hypot(head[0] - tail[0], head[1] - tail[1]) || 1, cost = 0;
    if (rids.length > 3000) return 0;
    for (var k = 0; k < 8; k++) {
      var f = nodeAtHead ? (1 - 10 / L) * k / 7 : 10 / L + (1 - 10 / L) * k / 7;
      var x = tail[0] + f * (head[0] - tail[0]), y = tail[1] + f * (head[1] - tail[1]);
      if (x < rect[0] || x > rect[2] || y < TS * 2.4 || y > rect[3]) cost += 100;
      for (var r = 0; r < ends.length; r++) {
        var a = P[ends[r][0]], b = P[ends[r][1]], dx = b[0] - a[0], dy = b[1] - a[1];
        var t = Math.max(0, Math.min(1, ((x - a[0]) * dx + (y - a[1]) * dy) / (dx * dx + dy * dy || 1)));
        var d = Math.hypot(a[0] + t * dx - x, a[1] + t * dy - y);
        if (d < 12) cost += (12 - d) / 12;
      }
    }
    return cost;
  }
  function draw(f) {
    cur = f;
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.fillStyle = "#fff"; g.fillRect(0, 0, W, H);
    P = ids.map(function (p) { return px(proj(D.particles[p][f])); });
    var rodPx = Math.max(2, Math.round(Math.min(W, H) / 110));
    ends = rids.map(function (r) { var n = D.rods[r].nodes; return [index[n[0]], index[n[1]]]; });
    var lens = ends.map(function (e) { return Math.hypot(P[e[1]][0] - P[e[0]][0], P[e[1]][1] - P[e[0]][1]); }).sort(function (a, b) { return a - b; });
    var med = lens.length ? lens[Math.floor(lens.length / 2)] : 10;
    rodPx = Math.max(1, Math.min(rodPx, Math.round(0.12 * med)));
    var tri = Math.max(2, Math.min(Math.max(9, rodPx * 3.5), 0.4 * med));
    g.lineCap = "round";
    // walls
    g.strokeStyle = "rgb(110,110,110)"; g.lineWidth = 2;
    if (V.box) {
      var b = V.box, cs;
      if (b.length === 4) cs = [[b[0], b[1]], [b[2], b[1]], [b[2], b[3]], [b[0], b[3]]].map(px);
      else cs = null;
      if (cs) { g.beginPath(); g.moveTo(cs[0][0], cs[0][1]); for (var i = 1; i < 4; i++) g.lineTo(cs[i][0], cs[i][1]); g.closePath(); g.stroke(); }
      else {
        for (var i = 0; i < 8; i++) [1, 2, 4].forEach(function (bit) {
          var j = i ^ bit; if (j < i) return;
          var c = function (m) { return px(proj([b[(m & 1) ? 3 : 0], b[(m & 2) ? 4 : 1], b[(m & 4) ? 5 : 2]])); };
          var p0 = c(i), p1 = c(j); g.beginPath(); g.moveTo(p0[0], p0[1]); g.lineTo(p1[0], p1[1]); g.stroke();
        });
      }
    }
    if (V.ground !== null && dim === 2) { var gy = OY - S * V.ground; g.beginPath(); g.moveTo(rect[0], gy); g.lineTo(rect[2], gy); g.stroke(); }
    // ghost: the undeformed structure
    if (V.ghost) {
      g.strokeStyle = "rgb(215,215,215)"; g.lineWidth = rodPx;
      ends.forEach(function (e) { var a = px(proj(V.rest[ids[e[0]]])), b = px(proj(V.rest[ids[e[1]]]));
        g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke(); });
    }
    // rods, farthest first in 3D; yielded ones wider with an orange halo
    var order = rids.map(function (_, r) { return r; });
    if (dim === 3) {
      var z = ids.map(function (p) { return depth(D.particles[p][f]); });
      order.sort(function (a, b) { return (z[ends[b][0]] + z[ends[b][1]]) - (z[ends[a][0]] + z[ends[a][1]]); });
    }
    order.forEach(function (r) {
      var e = ends[r], F = D.rods[rids[r]].force[f], y = yielded(rids[r], F);
      var a = P[e[0]], b = P[e[1]];
      if (y) { g.strokeStyle = y === 3 ? "rgb(0,200,230)" : "rgb(255,150,0)"; g.lineWidth = y === 1 ? rodPx + 4 : 2 * rodPx + 6;
        g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke(); }
      g.strokeStyle = colour(F); g.lineWidth = y > 1 ? 2 * rodPx : rodPx;
      g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
    });
    // particles: discs at their radius, joints as dots
    var nodeR = Math.min(Math.max(3, rodPx * 1.2), Math.max(1.5, 0.15 * med));
    ids.forEach(function (p, i) {
      var r = V.radius[p];
      if (r !== undefined && r * S >= 1.5) {
        g.fillStyle = "rgb(120,170,220)"; g.strokeStyle = "rgb(25,25,25)"; g.lineWidth = 1;
        g.beginPath(); g.arc(P[i][0], P[i][1], r * S, 0, 2 * Math.PI); g.fill(); g.stroke();
      } else if (structural[p] || r === undefined) {
        g.fillStyle = "rgb(25,25,25)"; g.beginPath(); g.arc(P[i][0], P[i][1], nodeR, 0, 2 * Math.PI); g.fill();
      }
    });
    // supports: a triangle under the joint, wheels for a roller
    Object.keys(V.support).forEach(function (p) {
      var c = P[index[p]], s = V.support[p], roller = !s.every(function (x) { return x; });
      g.fillStyle = "#fff"; g.strokeStyle = "rgb(25,25,25)"; g.lineWidth = 1.5;
      if (dim === 2 && s[0] && !s[1]) {
        g.beginPath(); g.moveTo(c[0], c[1]); g.lineTo(c[0] - 1.6 * tri, c[1] - tri); g.lineTo(c[0] - 1.6 * tri, c[1] + tri); g.closePath(); g.fill(); g.stroke();
        return;
      }
      g.beginPath(); g.moveTo(c[0], c[1]); g.lineTo(c[0] - tri, c[1] + 1.6 * tri); g.lineTo(c[0] + tri, c[1] + 1.6 * tri); g.closePath(); g.fill(); g.stroke();
      if (roller) [-0.55, 0.55].forEach(function (o) { g.beginPath(); g.arc(c[0] + o * tri, c[1] + 1.9 * tri, 0.28 * tri, 0, 2 * Math.PI); g.stroke(); });
    });
    // loads (pulling, green) and reactions (pushing into the support, purple), as in the frames
    boxes = [];
    var L = V.loads[f], la = [];
    Object.keys(L).forEach(function (p) { la.push([P[index[p]], L[p], norm(L[p])]); });
    V.moving[f].forEach(function (m) {
      var a = P[index[m[0]]], b = P[index[m[1]]], w = m[2];
      la.push([[a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])], m[3], norm(m[3])]);
    });
    drawArrows(la, "rgb(20,140,20)", true, 0);
    var ra = [], rbig = 0;
    Object.keys(V.reactions).forEach(function (p) { rbig = Math.max(rbig, norm(V.reactions[p][f])); });
    Object.keys(V.reactions).forEach(function (p) {
      var R = V.reactions[p][f], n = norm(R);
      if (n > 1e-3 * rbig && n > 0) ra.push([P[index[p]], R, n]);
    });
    if (ra.length > 12) ra = ra.sort(function (p, q) { return q[2] - p[2]; }).slice(0, 12);   // as the frames
    drawArrows(ra, "rgb(150,40,170)", false, 2.3 * tri);
    // node ids (named nodes, as the frames): in the first free corner beside the node
    if (V.node_ids) {
      g.font = "bold " + FS + "px sans-serif"; g.fillStyle = "rgb(60,60,60)";
      ids.forEach(function (p, i) {
        var w = g.measureText(p).width, c = P[i], r = (V.radius[p] || 0) * S + 4;
        [[1, -1], [-1, -1], [1, 1], [-1, 1]].some(function (q) {
          var x = q[0] > 0 ? c[0] + r : c[0] - r - w, y = q[1] < 0 ? c[1] - r : c[1] + r + FS;
          var bx = [x, y - FS, x + w, y + 2];
          if (overlaps(bx) || bx[0] < rect[0] || bx[2] > rect[2]) return false;
          boxes.push(bx); g.fillText(p, x, y); return true;
        });
      });
    }
    // rod labels: up to 40 rods, beside the rod's middle, never over another label
    if (V.labels && rids.length && rids.length <= 40) {
      g.font = FS + "px sans-serif";
      rids.forEach(function (rid, r) {
        var e = ends[r], a = P[e[0]], b = P[e[1]], txt = fmt(D.rods[rid].force[f]);
        var w = g.measureText(txt).width + 4, h = FS + 2, dx = b[0] - a[0], dy = b[1] - a[1], l = Math.hypot(dx, dy) || 1;
        var nx = -dy / l, ny = dx / l;
        var step = Math.abs(nx) * w / 2 + Math.abs(ny) * h / 2 + 3;
        [[0.5, 0], [0.5, 1], [0.5, -1], [0.3, 1], [0.7, -1], [0.3, -1], [0.7, 1], [0.5, 2], [0.5, -2]].some(function (c) {
          var cx = a[0] + c[0] * dx + nx * c[1] * step, cy = a[1] + c[0] * dy + ny * c[1] * step;
          var bx = [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2];
          if (bx[0] < rect[0] || bx[2] > rect[2] || bx[1] < TS * 2.4 || bx[3] > rect[3]) return false;
          if (overlaps(bx)) return false;
          boxes.push(bx);
          g.fillStyle = "rgba(255,255,255,0.85)"; g.fillRect(bx[0], bx[1], w, h);
          g.fillStyle = "#111"; g.textAlign = "center"; g.textBaseline = "middle"; g.fillText(txt, cx, cy);
          g.textAlign = "start"; g.textBaseline = "alphabetic";
          return true;
        });
      });
    }
    // time, and the colour bar with its yield marks
    g.fillStyle = "#111"; g.font = TS + "px sans-serif"; g.fillText("t = " + T[f].toFixed(3) + " s", 8, TS * 1.6);
    if (BAR) colourBar();
    slider.value = String(f);
    timeBox.textContent = "t = " + T[f].toFixed(3) + " s  (" + (f + 1) + " / " + NF + ")";
    document.body.setAttribute("data-fpm-frame", String(f));
    if (dim === 3) document.body.setAttribute("data-fpm-view", Math.round(az) + "," + Math.round(el));
    if (tipKey) showTip(tipKey);
  }
  function colourBar() {
    var x0 = W - BAR + TS * 0.6, bw = TS * 1.2, y0 = TS * 3.2, y1 = H - TS * 2, n = 96;
    for (var i = 0; i < n; i++) {
      var f = fmax * (1 - 2 * i / (n - 1));
      g.fillStyle = colour(f); g.fillRect(x0, y0 + (y1 - y0) * i / n, bw, (y1 - y0) / n + 1);
    }
    g.strokeStyle = "#333"; g.lineWidth = 1; g.strokeRect(x0, y0, bw, y1 - y0);
    g.fillStyle = "#111"; g.font = FS + "px sans-serif";
    g.fillText(unit, x0, y0 - 6);
    [[fmax, y0], [0, (y0 + y1) / 2], [-fmax, y1]].forEach(function (q) { g.fillText(q[0] ? fmt(q[0]) : "0", x0 + bw + 4, q[1] + FS / 3); });
    V.yield_marks.forEach(function (y) {
      var yy = (y0 + y1) / 2 - (y1 - y0) / 2 * y / fmax;
      g.strokeStyle = "rgb(255,150,0)"; g.lineWidth = 2; g.beginPath(); g.moveTo(x0 - 4, yy); g.lineTo(x0 + bw + 2, yy); g.stroke();
    });
  }
  // --- hover: the nearest rod or node, its values with units
  function showTip(key) {
    var kind = key[0], id = key[1], f = cur, lines = [], at = null;
    if (kind === "rod" && D.rods[id]) {
      var F = D.rods[id].force[f], n = D.rods[id].nodes;
      lines.push("rod " + id + " (" + n[0] + "–" + n[1] + ")");
      lines.push("N = " + fmt(F) + " " + unit + (F > 0 ? " tension" : F < 0 ? " compression" : ""));
      var y = yielded(id, F); if (y) lines.push(["", "has yielded (plastic strain)", "yielding", "buckled (on its Euler load)"][y]);
      var a = P[index[n[0]]], b = P[index[n[1]]]; at = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2];
    } else if (kind === "node" && D.particles[id]) {
      var i = index[id], x = D.particles[id][f], r = V.rest[id], s = structural[id] ? k : 1;
      var u = x.map(function (c, j) { return (c - r[j]) / s; });
      lines.push((structural[id] ? "node " : "body ") + id);
      var big = norm(u) >= 1, uu = big ? 1 : 1000;
      lines.push("displacement " + g3(norm(u) * uu) + (big ? " m (" : " mm (") + u.map(function (c) { return g3(c * uu); }).join(", ") + ")");
      if (V.speeds[id]) lines.push("speed " + g3(V.speeds[id][f]) + " m/s");
      if (V.reactions[id]) { var R = V.reactions[id][f];
        lines.push("reaction " + g3(norm(R) / uf) + " " + unit + " (" + R.map(function (c) { return g3(c / uf); }).join(", ") + ")"); }
      if (V.loads[f][id]) lines.push("load " + g3(norm(V.loads[f][id]) / uf) + " " + unit);
      at = P[i];
    }
    if (!at) { tip.style.display = "none"; return; }
    tip.textContent = lines.join("\n");
    tip.style.display = "block";
    tip.style.left = Math.min(at[0] + 12, W - 10) + "px"; tip.style.top = Math.max(at[1] - 40, 0) + "px";
    tip.setAttribute("data-key", kind + ":" + id);
  }
  function pick(mx, my) {
    var best = null, bd = 9;
    ids.forEach(function (p, i) { var d = Math.hypot(P[i][0] - mx, P[i][1] - my) - (V.radius[p] || 0) * S * (V.radius[p] ? 1 : 0);
      if (d < bd) { bd = d; best = ["node", p]; } });
    if (best) return best;
    bd = 6;
    rids.forEach(function (rid) {
      var n = D.rods[rid].nodes, a = P[index[n[0]]], b = P[index[n[1]]], dx = b[0] - a[0], dy = b[1] - a[1];
      var l2 = dx * dx + dy * dy || 1, t = Math.max(0, Math.min(1, ((mx - a[0]) * dx + (my - a[1]) * dy) / l2));
      var d = Math.hypot(a[0] + t * dx - mx, a[1] + t * dy - my);
      if (d < bd) { bd = d; best = ["rod", rid]; }
    });
    return best;
  }
  var drag = null;
  cv.addEventListener("pointermove", function (ev) {
    var b = cv.getBoundingClientRect(), mx = ev.clientX - b.left, my = ev.clientY - b.top;
    if (drag && dim === 3) {
      az = drag[2] - (mx - drag[0]) * 0.4; el = Math.max(-89, Math.min(89, drag[3] + (my - drag[1]) * 0.4));
      setBasis(); fit(); draw(cur); return;
    }
    tipKey = pick(mx, my);
    if (tipKey) showTip(tipKey); else tip.style.display = "none";
  });
  cv.addEventListener("pointerdown", function (ev) {
    var b = cv.getBoundingClientRect(); drag = [ev.clientX - b.left, ev.clientY - b.top, az, el];
  });
  window.addEventListener("pointerup", function () { drag = null; });
  cv.addEventListener("pointerleave", function () { tipKey = null; tip.style.display = "none"; });
  // --- play / pause / slider; the URL hash (#frame=K or last, #hover=rod:ID or node:ID, 3D:
  // #azimuth=A, #elevation=E in degrees, #drag=DX,DY px) pins a frame, a tooltip, a view
  var playing = NF > 1, last = null, acc = 0, fps = V.fps || 20;
  function setPlaying(p) { playing = p && NF > 1; play.textContent = playing ? "pause" : "play"; }
  play.addEventListener("click", function () { setPlaying(!playing); });
  slider.addEventListener("input", function () { setPlaying(false); draw(+slider.value); });
  function fromHash() {
    var h = decodeURIComponent(location.hash.replace(/^#/, "")), any = false;
    h.split("&").forEach(function (kv) {
      var q = kv.split("="), key = q[0], val = q.slice(1).join("=");
      if (key === "frame") {
        var f = val === "last" ? NF - 1 : Math.max(0, Math.min(NF - 1, parseInt(val, 10) || 0));
        slider.value = String(f); slider.dispatchEvent(new Event("input")); any = true;
      } else if ((key === "azimuth" || key === "elevation") && dim === 3 && isFinite(parseFloat(val))) {
        if (key === "azimuth") az = parseFloat(val); else el = Math.max(-89, Math.min(89, parseFloat(val)));
        setBasis(); fit(); any = true;
      } else if (key === "drag" && dim === 3) {    // a drag of (dx, dy) px across the canvas, as a mouse
        var q = val.split(",").map(parseFloat), bb = cv.getBoundingClientRect();
        var x0 = bb.left + W / 2, y0 = bb.top + H / 2;
        cv.dispatchEvent(new PointerEvent("pointerdown", {clientX: x0, clientY: y0, bubbles: true}));
        cv.dispatchEvent(new PointerEvent("pointermove", {clientX: x0 + q[0], clientY: y0 + q[1], bubbles: true}));
        window.dispatchEvent(new PointerEvent("pointerup", {bubbles: true}));
        any = true;
      } else if (key === "hover") {
        var c = val.indexOf(":"); tipKey = [val.slice(0, c), val.slice(c + 1)]; any = true;
      }
    });
    return any;
  }
  window.addEventListener("hashchange", function () { fromHash(); draw(cur); });
  function tick(ts) {
    if (playing) {
      if (last !== null) acc += (ts - last) / 1000;
      var adv = Math.floor(acc * fps);
      if (adv > 0) { acc -= adv / fps; draw((cur + adv) % NF); }
    }
    last = ts;
    requestAnimationFrame(tick);
  }
  var legend = [];
  if (rids.length) legend.push("red tension, blue compression (colour bar ±" + fmt(fmax).replace("+", "") + " " + unit + "), orange halo yielding (thin: has yielded)" + (V.yield_marks.length ? ", orange ticks on the bar: yield forces" : ""), "green loads, purple reactions");
  if (k !== 1) legend.push("structure's displacements × " + g3(k) + (V.scale_note ? " (" + V.scale_note + ")" : "") + (Object.keys(V.radius).length ? "; free bodies at their true positions" : ""));
  if (V.frames_note) legend.push(V.frames_note);
  if (Object.keys(V.reactions).length > 12) legend.push("reactions: the 12 largest of " + Object.keys(V.reactions).length);
  legend.push("hover a rod or a node for its values" + (dim === 3 ? "; drag to turn the view" : ""));
  document.getElementById("fpm-legend").textContent = legend.join("; ");
  if (fromHash()) setPlaying(false);
  draw(cur);
  document.body.setAttribute("data-fpm-ready", "true");
  requestAnimationFrame(tick);
}
})();
"""
