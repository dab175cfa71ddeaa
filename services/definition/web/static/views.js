// 2D top view and 3D view of a mission: shapes (green), waypoints (red) with sensor bearings (yellow),
// trajectory (orange), take-off/landing (blue), vehicle (magenta), the previewed waypoint (black ring).
// Local ENU metres around take-off.
"use strict";
const Views = {};
Views.enu = function (origin, p) {
  const lat0 = origin.latitude_deg * Math.PI / 180;
  return [
    (p.longitude_deg - origin.longitude_deg) * Math.cos(lat0) * 111320,
    (p.latitude_deg - origin.latitude_deg) * 110540,
    p.height_above_takeoff_m || 0,
  ];
};
function circle3(c, normal, r, n) {
  // points of a circle of radius r around c, in the plane orthogonal to normal
  const len = Math.hypot(...normal) || 1, w = normal.map((x) => x / len);
  let a = Math.abs(w[2]) < 0.9 ? [0, 0, 1] : [1, 0, 0];
  let u = [a[1] * w[2] - a[2] * w[1], a[2] * w[0] - a[0] * w[2], a[0] * w[1] - a[1] * w[0]];
  const ul = Math.hypot(...u); u = u.map((x) => x / ul);
  const v = [w[1] * u[2] - w[2] * u[1], w[2] * u[0] - w[0] * u[2], w[0] * u[1] - w[1] * u[0]];
  const pts = [];
  for (let k = 0; k <= n; k++) {
    const t = (2 * Math.PI * k) / n;
    pts.push([0, 1, 2].map((i) => c[i] + r * (Math.cos(t) * u[i] + Math.sin(t) * v[i])));
  }
  return pts;
}
Views.shapeLines = function (origin, s) {
  const P = (p) => Views.enu(origin, p), sub = (a, b) => a.map((x, i) => x - b[i]);
  const add = (a, b) => a.map((x, i) => x + b[i]);
  switch (s.kind) {
    case "point": { const p = P(s.position); return [[p, add(p, [0, 0, 0.01])]]; }
    case "line": return [[P(s.start), P(s.end)]];
    case "catenary": {
      const a = P(s.start), b = P(s.end), pts = [];
      for (let k = 0; k <= 20; k++) { const t = k / 20, sag = 4 * s.sag_m * t * (1 - t);
        pts.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2]) - sag]); }
      return [pts];
    }
    case "polyline": return [s.vertices.map(P)];
    case "polygon": { const v = s.vertices.map(P); return [[...v, v[0]]]; }
    case "circle": return [circle3(P(s.center), s.normal_enu, s.radius_m, 48)];
    case "cylinder": case "truncated_cylinder": case "cone": case "truncated_cone": {
      const b = P(s.bottom_center || s.base_center), t = P(s.top_center || s.apex), axis = sub(t, b);
      const rb = s.radius_m, rt = s.kind.includes("cylinder") ? s.radius_m : 0;
      const cb = circle3(b, axis, rb, 48), ct = circle3(t, axis, rt, 48), lines = [cb];
      if (rt > 0) lines.push(ct);
      for (let k = 0; k < 48; k += 6) lines.push([cb[k], ct[k]]);
      return lines;
    }
    case "prism": {
      const base = s.base_vertices.map(P), top = base.map((p) => add(p, s.top_offset_enu_m));
      return [[...base, base[0]], [...top, top[0]], ...base.map((p, k) => [p, top[k]])];
    }
    case "pyramid": {
      const base = s.base_vertices.map(P), apex = P(s.apex);
      return [[...base, base[0]], ...base.map((p) => [p, apex])];
    }
    default: return [];
  }
};
Views.scene = function (spec, calc, vehicle, selected) {
  // everything to draw, as {color, width, lines: [[[e,n,u]...]...], dots: [[e,n,u]...]}
  const o = spec.takeoff, items = [];
  const shapes = [];
  for (const i of spec.inspections || []) try { shapes.push(...Views.shapeLines(o, i.shape)); } catch (e) { /* incomplete */ }
  items.push({ color: "#1a9c3c", width: 2, lines: shapes, dots: [] });
  const obstacles = [];
  for (const ob of spec.obstacles || []) try { obstacles.push(...Views.shapeLines(o, ob.shape)); } catch (e) { /* */ }
  items.push({ color: "#777", width: 1, lines: obstacles, dots: [] });
  items.push({ color: "#1f5fd1", width: 1, lines: [], dots: [[0, 0, 0], Views.enu(o, spec.landing)], size: 5 });
  if (calc) {
    const wps = calc.flight_plan.waypoints.map((w) => w.position_enu_m);
    const bearings = calc.flight_plan.waypoints.filter((w) => w.role === "inspection").map((w) => {
      const y = (w.yaw_deg * Math.PI) / 180, t = (w.tilt_deg * Math.PI) / 180, L = 4, p = w.position_enu_m;
      return [p, [p[0] + L * Math.cos(t) * Math.sin(y), p[1] + L * Math.cos(t) * Math.cos(y), p[2] + L * Math.sin(t)]];
    });
    const samples = (calc.prediction && calc.prediction.samples_enu_m) || wps;
    items.push({ color: "#f08c00", width: 2, lines: [samples], dots: [] });
    items.push({ color: "#e0c000", width: 1.5, lines: bearings, dots: [] });
    items.push({ color: "#d11f1f", width: 1, lines: [], dots: wps, size: 3.5 });
    const chosen = calc.flight_plan.waypoints.find((w) => w.index === selected);
    if (chosen) items.push({ color: "#111", width: 2, lines: [], dots: [], rings: [chosen.position_enu_m], size: 7 });
  }
  if (vehicle) items.push({ color: "#c000c0", width: 1, lines: [], dots: [Views.enu(o, vehicle)], size: 7 });
  return items;
};
function bounds(items, project) {
  let lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
  for (const it of items) for (const p of [...it.lines.flat(), ...it.dots]) {
    const q = project(p); lo = [Math.min(lo[0], q[0]), Math.min(lo[1], q[1])]; hi = [Math.max(hi[0], q[0]), Math.max(hi[1], q[1])];
  }
  if (!isFinite(lo[0])) return { lo: [-10, -10], hi: [10, 10] };
  return { lo, hi };
}
function paint(canvas, items, project, caption) {
  const ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
  ctx.clearRect(0, 0, W, H);
  ctx.fillStyle = "#fbfbf8"; ctx.fillRect(0, 0, W, H);
  const { lo, hi } = bounds(items, project);
  const span = Math.max(hi[0] - lo[0], hi[1] - lo[1], 10) * 1.15;
  const cx = (lo[0] + hi[0]) / 2, cy = (lo[1] + hi[1]) / 2, k = Math.min(W, H) / span;
  const xy = (p) => { const q = project(p); return [W / 2 + (q[0] - cx) * k, H / 2 - (q[1] - cy) * k]; };
  canvas.toPixel = xy;  // for picking what was drawn (Views.nearest)
  for (const it of items) {
    ctx.strokeStyle = it.color; ctx.fillStyle = it.color; ctx.lineWidth = it.width;
    for (const line of it.lines) {
      if (!line.length) continue;
      ctx.beginPath(); line.forEach((p, i) => { const [x, y] = xy(p); i ? ctx.lineTo(x, y) : ctx.moveTo(x, y); }); ctx.stroke();
    }
    for (const p of it.dots) { const [x, y] = xy(p); ctx.beginPath(); ctx.arc(x, y, it.size || 3, 0, 2 * Math.PI); ctx.fill(); }
    for (const p of it.rings || []) { const [x, y] = xy(p); ctx.beginPath(); ctx.arc(x, y, it.size || 6, 0, 2 * Math.PI); ctx.stroke(); }
  }
  ctx.fillStyle = "#333"; ctx.font = "12px sans-serif"; ctx.fillText(caption + " — scale " + (span / 1.15).toFixed(0) + " m", 8, 16);
}
// The index of the point drawn nearest a mouse event on a painted canvas, or -1 if none within max_px.
Views.nearest = function (canvas, event, points, maxPx) {
  if (!canvas.toPixel) return -1;
  const r = canvas.getBoundingClientRect();
  const x = (event.clientX - r.left) * canvas.width / r.width, y = (event.clientY - r.top) * canvas.height / r.height;
  let best = -1, bestD = maxPx;
  points.forEach((p, i) => { const [u, v] = canvas.toPixel(p), d = Math.hypot(u - x, v - y); if (d <= bestD) { best = i; bestD = d; } });
  return best;
};
Views.top = function (canvas, items) { paint(canvas, items, (p) => [p[0], p[1]], "2D top view (E right, N up)"); };
Views.threeD = function (canvas, items, cam) {
  const az = cam.az, el = cam.el;
  const project = (p) => {
    const x = p[0] * Math.cos(az) - p[1] * Math.sin(az);
    const d = p[0] * Math.sin(az) + p[1] * Math.cos(az);
    return [x, p[2] * Math.cos(el) + d * Math.sin(el)];
  };
  paint(canvas, items, project, "3D view (drag to orbit)");
};
Views.orbit = function (canvas, cam, redraw) {
  let drag = null;
  canvas.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY]; });
  window.addEventListener("mouseup", () => { drag = null; });
  canvas.addEventListener("mousemove", (e) => {
    if (!drag) return;
    cam.az += (e.clientX - drag[0]) * 0.01;
    cam.el = Math.max(-1.5, Math.min(1.5, cam.el + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY]; redraw();
  });
};
