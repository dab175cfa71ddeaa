// The mission author's HMI: list, the three panels of the paper (details, 3D + 2D views, inspection form).
"use strict";
const App = { schema: null, mission: null, spec: null, etag: null, calc: null, cam: { az: 0.6, el: 0.5 }, sel: 0 };

function redraw() {
  if (!App.spec) return;
  const items = Views.scene(App.spec, App.calc, null, Preview.index);
  Views.threeD(document.getElementById("view3d"), items, App.cam);
  Views.top(document.getElementById("view2d"), items);
}

function renderDetails() {
  const box = document.getElementById("details");
  box.replaceChildren();
  const props = App.schema.properties;
  for (const k of ["id", "description", "takeoff", "landing", "vehicle", "visit_order", "obstacles"]) {
    box.append(Form.render(props[k], App.spec, k, k, redraw, App.spec.takeoff));
  }
}

function renderInspection() {
  const select = document.getElementById("inspection-select");
  select.replaceChildren();
  App.spec.inspections.forEach((ins, i) => select.append(MDS.el("option", { value: i, text: ins.id + " (" + ins.shape.kind + ")" })));
  App.sel = Math.min(App.sel, App.spec.inspections.length - 1);
  select.value = App.sel;
  const form = document.getElementById("inspection-form");
  form.replaceChildren();
  if (App.sel < 0) return;
  const itemSchema = App.schema.properties.inspections.items;
  form.append(Form.render(itemSchema, App.spec.inspections, App.sel, "inspection", () => { redraw(); }, App.spec.takeoff));
}

function showMission(view, etag) {
  App.mission = view;
  App.etag = etag;
  App.spec = JSON.parse(JSON.stringify(view.spec));
  document.getElementById("state").textContent = view.state;
  document.getElementById("version").textContent = "v" + view.version + (view.pilot_id ? " · pilot " + view.pilot_id : "");
  const d = MDS.duration(view.estimated_duration_s);
  document.getElementById("duration").textContent = d;
  document.getElementById("duration2").textContent = d;
  renderDetails();
  renderInspection();
  redraw();
}

async function loadCalc() {
  App.calc = null;
  if (App.mission && App.mission.calculated) {
    App.calc = (await MDS.api("GET", "/api/missions/" + App.mission.id + "/calc")).data;
  }
  Preview.show(App.mission.id, App.mission.spec, App.calc);
  redraw();
}

async function refreshList() {
  const list = document.getElementById("mission-list");
  const missions = (await MDS.api("GET", "/api/missions")).data;
  list.replaceChildren();
  for (const m of missions) {
    const li = MDS.el("li", { "data-id": m.id },
      MDS.el("a", { href: "#", text: m.spec.id + " — " + m.state, onclick: (e) => { e.preventDefault(); open(m.id); } }));
    if (App.mission && App.mission.id === m.id) li.className = "current";
    list.append(li);
  }
}

async function open(id) {
  const r = await MDS.api("GET", "/api/missions/" + id);
  showMission(r.data, r.etag);
  await loadCalc();
  await refreshList();
}

async function run(label, fn) {
  try { MDS.status(label + "…"); await fn(); MDS.status(label + ": done"); }
  catch (e) { MDS.status(label + " failed: " + e.message, true); }
}

async function action(name, body) {
  const r = await MDS.api("POST", "/api/missions/" + App.mission.id + "/" + name, body, { "If-Match": App.etag });
  await open(r.data.id);
}

async function start(me) {
  if (me.role !== "user") { MDS.status("this page is for mission authors; pilots use /pilot", true); return; }
  App.schema = (await MDS.api("GET", "/api/schema/mission")).data;
  const pilots = (await MDS.api("GET", "/api/pilots")).data;
  const select = document.getElementById("pilot-select");
  select.replaceChildren(...pilots.map((p) => MDS.el("option", { value: p.id, text: p.display_name + " (" + p.id + ")" })));
  document.getElementById("date").value = new Date().toISOString().slice(0, 10);
  await refreshList();
}

document.getElementById("new").addEventListener("click", () => run("new mission", async () => {
  const template = (await MDS.api("GET", "/api/template")).data;
  const r = await MDS.api("POST", "/api/missions", template);
  await open(r.data.id);
}));
document.getElementById("save").addEventListener("click", () => run("save", async () => {
  const r = await MDS.api("PUT", "/api/missions/" + App.mission.id, App.spec, { "If-Match": App.etag });
  await open(r.data.id);
}));
document.getElementById("generate").addEventListener("click", () => run("generate", () => action("generate")));
document.getElementById("clone").addEventListener("click", () => run("clone", async () => {
  const r = await MDS.api("POST", "/api/missions/" + App.mission.id + "/clone");
  await open(r.data.id);
}));
document.getElementById("cancel").addEventListener("click", () => run("cancel", () => action("cancel")));
document.getElementById("approve").addEventListener("click", () => run("approve", () => action("approve", {
  pilot_id: document.getElementById("pilot-select").value,
  scheduled_date: document.getElementById("date").value || null,
})));
document.getElementById("dl-wpl").addEventListener("click", () =>
  MDS.download("/api/missions/" + App.mission.id + "/mission.waypoints", App.mission.id + ".waypoints"));
document.getElementById("dl-plan").addEventListener("click", () =>
  MDS.download("/api/missions/" + App.mission.id + "/mission.plan", App.mission.id + ".plan"));
document.getElementById("dl-text").addEventListener("click", () => run("text view", async () => {
  document.getElementById("text-view").textContent = (await MDS.api("GET", "/api/missions/" + App.mission.id + "/text")).data;
}));
document.getElementById("inspection-select").addEventListener("change", (e) => { App.sel = Number(e.target.value); renderInspection(); });
document.getElementById("add-inspection").addEventListener("click", () => {
  const ins = Form.defaultFor(App.schema.properties.inspections.items, App.spec.takeoff);
  ins.id = "inspection-" + (App.spec.inspections.length + 1);
  ins.processes = [Object.assign(Form.defaultFor(App.schema.properties.inspections.items.properties.processes.items), {
    id: "p1", sensor_id: App.spec.vehicle.sensors[0].id, linear_sampling_distance_m: 5 })];
  App.spec.inspections.push(ins); App.sel = App.spec.inspections.length - 1; renderInspection(); redraw();
});
document.getElementById("remove-inspection").addEventListener("click", () => {
  App.spec.inspections.splice(App.sel, 1); App.sel = 0; renderInspection(); redraw();
});
Views.orbit(document.getElementById("view3d"), App.cam, redraw);
Preview.attach(document.getElementById("view2d"));
Preview.onChange = redraw;
MDS.signin((me) => run("load", () => start(me)));
