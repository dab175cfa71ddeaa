// The pilot app: inbox (acknowledge), assigned missions, preview, accept / decline / start / end, live view.
"use strict";
const Pilot = { mission: null, etag: null, calc: null, vehicle: null, cam: { az: 0.6, el: 0.5 }, timer: null };

function redraw() {
  if (!Pilot.mission) return;
  const items = Views.scene(Pilot.mission.spec, Pilot.calc, Pilot.vehicle, Preview.index);
  Views.threeD(document.getElementById("view3d"), items, Pilot.cam);
  Views.top(document.getElementById("view2d"), items);
}

async function refresh() {
  const inbox = (await MDS.api("GET", "/api/pilot/inbox")).data.notifications;
  const ul = document.getElementById("inbox");
  ul.replaceChildren();
  for (const n of inbox) {
    const f = n.facts;
    const text = f ? `${f.title}: ${f.scheduled_date}, ${f.takeoff_latitude_deg.toFixed(5)}, ${f.takeoff_longitude_deg.toFixed(5)},`
      + ` ${MDS.duration(f.estimated_duration_s)}, ${f.flights} flight(s), vehicle ${f.vehicle_id} ${f.vehicle_model}` : n.text;
    ul.append(MDS.el("li", { class: "notification" }, MDS.el("span", { text: text + " " }),
      MDS.el("a", { href: "#", text: "preview", onclick: (e) => { e.preventDefault(); open(n.mission_id).catch(() => MDS.status("mission no longer available", true)); } }),
      " ",
      MDS.el("button", { class: "small", text: "OK", onclick: async () => {
        await MDS.api("POST", "/api/pilot/inbox/" + n.notification_id + "/ack"); setTimeout(refresh, 300); } })));
  }
  const missions = (await MDS.api("GET", "/api/missions")).data;
  const ml = document.getElementById("missions");
  ml.replaceChildren(...missions.map((m) => MDS.el("li", { "data-id": m.id },
    MDS.el("a", { href: "#", text: m.spec.id + " — " + m.state + (m.scheduled_date ? " — " + m.scheduled_date : ""),
      onclick: (e) => { e.preventDefault(); open(m.id); } }))));
}

async function open(id) {
  const r = await MDS.api("GET", "/api/missions/" + id);
  Pilot.mission = r.data; Pilot.etag = r.etag;
  document.getElementById("title").textContent = r.data.spec.id;
  document.getElementById("state").textContent = r.data.state;
  document.getElementById("duration").textContent = MDS.duration(r.data.estimated_duration_s);
  Pilot.calc = r.data.calculated ? (await MDS.api("GET", "/api/missions/" + id + "/calc")).data : null;
  document.getElementById("text-view").textContent = (await MDS.api("GET", "/api/missions/" + id + "/text")).data;
  Preview.show(id, r.data.spec, Pilot.calc);
  redraw();
  clearInterval(Pilot.timer);
  if (r.data.state === "FLYING") Pilot.timer = setInterval(live, 1000);
}

async function live() {
  if (!Pilot.mission) return;
  const r = (await MDS.api("GET", "/api/missions/" + Pilot.mission.id + "/live")).data;
  Pilot.vehicle = r.position ? { latitude_deg: r.position.latitude_deg, longitude_deg: r.position.longitude_deg,
    height_above_takeoff_m: r.position.altitude_above_home_m } : null;
  document.getElementById("live-text").textContent = r.position
    ? `${r.vehicle_id}: ${r.position.latitude_deg.toFixed(6)}, ${r.position.longitude_deg.toFixed(6)}, ${r.position.altitude_above_home_m.toFixed(1)} m above home`
    : `${r.vehicle_id}: no position yet`;
  redraw();
}

async function step(name) {
  try {
    const r = await MDS.api("POST", "/api/missions/" + Pilot.mission.id + "/" + name, undefined, { "If-Match": Pilot.etag });
    MDS.status(name + ": mission is now " + r.data.state);
    document.getElementById("state").textContent = r.data.state;
    if (r.data.state === "DECLINED") { Pilot.mission = null; Preview.show(null, null, null); }
    else await open(r.data.id);
    await refresh();
  } catch (e) { MDS.status(name + " failed: " + e.message, true); }
}

for (const name of ["accept", "decline", "start", "end"]) document.getElementById(name).addEventListener("click", () => step(name));
document.getElementById("dl-wpl").addEventListener("click", () =>
  MDS.download("/api/missions/" + Pilot.mission.id + "/mission.waypoints", Pilot.mission.id + ".waypoints"));
document.getElementById("dl-plan").addEventListener("click", () =>
  MDS.download("/api/missions/" + Pilot.mission.id + "/mission.plan", Pilot.mission.id + ".plan"));
Views.orbit(document.getElementById("view3d"), Pilot.cam, redraw);
Preview.attach(document.getElementById("view2d"));
Preview.onChange = redraw;
MDS.signin(async (me) => {
  if (me.role !== "pilot") { MDS.status("this page is for pilots", true); return; }
  await refresh();
  setInterval(() => refresh().catch(() => {}), 5000);
});
