// Shared by the HMI and the pilot app: the API client (bearer token in sessionStorage) and small helpers.
"use strict";
const MDS = {};
MDS.token = () => sessionStorage.getItem("mds-token") || "";
MDS.setToken = (t) => sessionStorage.setItem("mds-token", t.trim());
MDS.api = async function (method, path, body, headers) {
  const h = Object.assign({ Authorization: "Bearer " + MDS.token() }, headers || {});
  if (body !== undefined) h["Content-Type"] = "application/json";
  const r = await fetch(path, { method, headers: h, body: body === undefined ? undefined : JSON.stringify(body) });
  const type = r.headers.get("content-type") || "";
  const data = type.includes("json") ? await r.json() : await r.text();
  if (!r.ok) {
    const message = (data && data.message) || (typeof data === "string" ? data : r.statusText);
    const err = new Error(r.status + ": " + message);
    err.status = r.status;
    throw err;
  }
  return { data, etag: r.headers.get("etag") };
};
MDS.el = function (tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (k === "text") e.textContent = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const c of children) if (c != null) e.append(c);
  return e;
};
MDS.status = function (text, bad) {
  const s = document.getElementById("status");
  s.textContent = text;
  s.className = bad ? "bad" : "";
};
MDS.duration = (s) => (s == null ? "-" : Math.floor(s / 60) + " min " + Math.round(s % 60) + " s");
MDS.download = async function (path, filename) {
  const r = await fetch(path, { headers: { Authorization: "Bearer " + MDS.token() } });
  if (!r.ok) { MDS.status("download failed: " + r.status, true); return; }
  const url = URL.createObjectURL(await r.blob());
  const a = MDS.el("a", { href: url, download: filename });
  document.body.append(a); a.click(); a.remove(); URL.revokeObjectURL(url);
};
MDS.signin = async function (onReady) {
  const input = document.getElementById("token");
  input.value = MDS.token();
  document.getElementById("signin").addEventListener("click", async () => {
    MDS.setToken(input.value);
    try {
      const me = (await MDS.api("GET", "/api/me")).data;
      document.getElementById("whoami").textContent = me.display_name + " (" + me.role + ")";
      MDS.status("signed in as " + me.id);
      onReady(me);
    } catch (e) { MDS.status(e.message, true); }
  });
  if (MDS.token()) document.getElementById("signin").click();
};
