// The simulated camera preview, shared by the HMI and the pilot app: pick a waypoint (list or a click on the
// map view) and a sensor; the server renders what that sensor sees from there
// (GET /api/missions/{id}/waypoints/{index}/preview.png), as the onboard controller will.
"use strict";
const Preview = { missionId: null, calc: null, index: null, url: null, asked: 0, onChange: null };

Preview.els = () => ({
  box: document.getElementById("preview"),
  waypoint: document.getElementById("preview-waypoint"),
  sensor: document.getElementById("preview-sensor"),
  img: document.getElementById("preview-img"),
  caption: document.getElementById("preview-caption"),
});

Preview.label = function (w) {
  return "#" + w.index + " " + w.role + (w.inspection_id ? " · " + w.inspection_id : "")
    + " · " + w.height_above_takeoff_m.toFixed(1) + " m";
};

// Show the preview panel for a mission (calc null: nothing to preview until it is generated).
Preview.show = function (missionId, spec, calc) {
  const e = Preview.els();
  const same = Preview.missionId === missionId && Preview.calc && calc;
  Preview.missionId = missionId;
  Preview.calc = calc;
  if (!calc) {
    Preview.index = null;
    e.waypoint.replaceChildren();
    e.sensor.replaceChildren();
    Preview.clear("generate the mission to preview what its sensors will see");
    return;
  }
  const wps = calc.flight_plan.waypoints;
  e.waypoint.replaceChildren(...wps.map((w) => MDS.el("option", { value: w.index, text: Preview.label(w) })));
  e.sensor.replaceChildren(MDS.el("option", { value: "", text: "sensor measuring there" }),
    ...spec.vehicle.sensors.map((s) => MDS.el("option", { value: s.id, text: s.id + " (" + s.kind + ")" })));
  const keep = same && wps.some((w) => w.index === Preview.index);
  const first = wps.find((w) => w.role === "inspection") || wps[0];
  Preview.select(keep ? Preview.index : first.index);
};

Preview.clear = function (text) {
  const e = Preview.els();
  if (Preview.url) { URL.revokeObjectURL(Preview.url); Preview.url = null; }
  e.img.removeAttribute("src");
  e.img.hidden = true;
  e.caption.textContent = text;
};

Preview.select = async function (index) {
  const e = Preview.els();
  if (!Preview.calc) return;
  Preview.index = Number(index);
  e.waypoint.value = String(Preview.index);
  if (Preview.onChange) Preview.onChange(Preview.index);
  const asked = ++Preview.asked;  // a slower, older answer must not replace a newer one
  const sensor = e.sensor.value;
  const size = "?width=" + e.img.getAttribute("width") + "&height=" + e.img.getAttribute("height");
  const query = size + (sensor ? "&sensor=" + encodeURIComponent(sensor) : "");
  const path = "/api/missions/" + encodeURIComponent(Preview.missionId) + "/waypoints/" + Preview.index + "/preview.png" + query;
  e.caption.textContent = "rendering waypoint #" + Preview.index + "…";
  try {
    const r = await fetch(path, { headers: { Authorization: "Bearer " + MDS.token() } });
    if (asked !== Preview.asked) return;
    if (!r.ok) {
      const body = await r.json().catch(() => ({}));
      Preview.clear("no preview: " + r.status + " " + (body.message || r.statusText));
      return;
    }
    const blob = await r.blob();
    if (asked !== Preview.asked) return;
    if (Preview.url) URL.revokeObjectURL(Preview.url);
    Preview.url = URL.createObjectURL(blob);
    e.img.src = Preview.url;
    e.img.hidden = false;
    const w = Preview.calc.flight_plan.waypoints.find((x) => x.index === Preview.index);
    const p = w.position_enu_m.map((v) => v.toFixed(1)).join(", ");
    e.caption.textContent = "waypoint #" + w.index + " (" + w.role + ") at E,N,U " + p + " m, yaw "
      + w.yaw_deg.toFixed(0) + "°, gimbal " + Number(r.headers.get("X-MDS-Tilt-Deg")).toFixed(0) + "° — "
      + (r.headers.get("X-MDS-Sensor") || "sensor");
  } catch (err) {
    if (asked === Preview.asked) Preview.clear("no preview: " + err.message);
  }
};

// Wire the selects, and a click on the map view (the waypoint nearest the click, within 12 px).
Preview.attach = function (mapCanvas) {
  const e = Preview.els();
  e.waypoint.addEventListener("change", () => Preview.select(e.waypoint.value));
  e.sensor.addEventListener("change", () => { if (Preview.index !== null) Preview.select(Preview.index); });
  mapCanvas.addEventListener("click", (ev) => {
    if (!Preview.calc) return;
    const wps = Preview.calc.flight_plan.waypoints;
    const k = Views.nearest(mapCanvas, ev, wps.map((w) => w.position_enu_m), 12);
    if (k >= 0) Preview.select(wps[k].index);
  });
};
