// Forms rendered from the mission's JSON Schema (served by /api/schema/mission): a new shape kind in
// MissionSpec needs no new HTML. Values are edited in place in a plain JS object.
"use strict";
const Form = {};
Form.nonNull = (s) => (s.anyOf ? s.anyOf.find((x) => x.type !== "null") || s : s);
Form.defaultFor = function (schema, anchor) {
  const s = Form.nonNull(schema);
  if ("default" in schema) return JSON.parse(JSON.stringify(schema.default));
  if ("const" in s) return s.const;
  if (s.oneOf) return Form.defaultFor(s.oneOf[0], anchor);
  if (s.enum) return s.enum[0];
  if (s.type === "object") {
    const v = {};
    for (const [k, p] of Object.entries(s.properties || {})) {
      if ((s.required || []).includes(k) || "default" in p) v[k] = Form.defaultFor(p, anchor);
    }
    if (anchor && "latitude_deg" in v) { v.latitude_deg = anchor.latitude_deg; v.longitude_deg = anchor.longitude_deg; }
    return v;
  }
  if (s.type === "array") {
    if (s.prefixItems) return s.prefixItems.map((p) => Form.defaultFor(p, anchor));
    return Array.from({ length: s.minItems || 0 }, () => Form.defaultFor(s.items, anchor));
  }
  if (s.type === "number" || s.type === "integer") {
    if (s.exclusiveMinimum !== undefined) return s.exclusiveMinimum + 1;
    if (s.minimum !== undefined) return Math.max(s.minimum, 0);
    return 0;
  }
  if (s.type === "boolean") return false;
  if (s.type === "string") return s.minLength ? "x" : "";
  return null;
};
// render(schema, holder, key, label, onChange, anchor): an editor of holder[key]
Form.render = function (schema, holder, key, label, onChange, anchor) {
  const s = Form.nonNull(schema), nullable = !!(schema.anyOf && schema.anyOf.some((x) => x.type === "null"));
  const path = label;
  const title = (schema.description || s.description || "");
  if (s.oneOf) {
    const kinds = s.oneOf.map((o) => o.properties.kind.const);
    const box = MDS.el("fieldset", { class: "union" }, MDS.el("legend", { text: label }));
    const select = MDS.el("select", { "data-field": path + ".kind" });
    for (const k of kinds) select.append(MDS.el("option", { value: k, text: k }));
    select.value = holder[key].kind;
    const body = MDS.el("div");
    const draw = () => {
      body.replaceChildren();
      const option = s.oneOf[kinds.indexOf(holder[key].kind)];
      for (const [k, p] of Object.entries(option.properties)) {
        if (k === "kind") continue;
        if (!(k in holder[key])) holder[key][k] = Form.defaultFor(p, anchor);
        body.append(Form.render(p, holder[key], k, k, onChange, anchor));
      }
    };
    select.addEventListener("change", () => {
      holder[key] = Form.defaultFor(s.oneOf[kinds.indexOf(select.value)], anchor);
      draw(); onChange();
    });
    box.append(select, body); draw();
    return box;
  }
  if (s.type === "object") {
    const box = MDS.el("fieldset", {}, MDS.el("legend", { text: label, title }));
    if (holder[key] == null) holder[key] = Form.defaultFor(s, anchor);
    for (const [k, p] of Object.entries(s.properties || {})) {
      if (!(k in holder[key]) && !(s.required || []).includes(k) && !("default" in p)) continue;
      box.append(Form.render(p, holder[key], k, k, onChange, anchor));
    }
    return box;
  }
  if (s.type === "array" && s.prefixItems) {
    const row = MDS.el("div", { class: "row" }, MDS.el("label", { text: label, title }));
    const redo = () => { row.replaceWith(Form.render(schema, holder, key, label, onChange, anchor)); onChange(); };
    if (holder[key] == null) {
      // a nullable vector (an oblique solid's base normal) stays null, the model's default, until set;
      // a zero normal is invalid, so a normal starts as "up"
      row.append(MDS.el("button", { type: "button", class: "small", text: "set", onclick: () => {
        holder[key] = String(key).endsWith("normal_enu") ? [0, 0, 1] : Form.defaultFor(s, anchor); redo(); } }));
      return row;
    }
    s.prefixItems.forEach((p, i) => row.append(Form.render(p, holder[key], i, "", onChange, anchor)));
    if (nullable) row.append(MDS.el("button", { type: "button", class: "small", text: "clear",
      onclick: () => { holder[key] = null; redo(); } }));
    return row;
  }
  if (s.type === "array") {
    const box = MDS.el("fieldset", { class: "list" }, MDS.el("legend", { text: label, title }));
    // a nullable list stays null (the model's default) until something is added, and goes back when emptied
    const list = () => holder[key] || [];
    const draw = () => {
      box.replaceChildren(MDS.el("legend", { text: label + " (" + list().length + ")" }));
      list().forEach((_, i) => {
        const item = Form.render(s.items, holder[key], i, label + " " + (i + 1), onChange, anchor);
        item.append(MDS.el("button", { type: "button", class: "small", text: "remove",
          onclick: () => { holder[key].splice(i, 1); if (nullable && !holder[key].length) holder[key] = null; draw(); onChange(); } }));
        box.append(item);
      });
      box.append(MDS.el("button", { type: "button", class: "small", text: "add",
        onclick: () => { holder[key] = [...list(), Form.defaultFor(s.items, anchor)]; draw(); onChange(); } }));
    };
    draw();
    return box;
  }
  const wrap = MDS.el("label", { class: "field", title }, label ? MDS.el("span", { text: label }) : null);
  let input;
  if (s.enum || "const" in s) {
    input = MDS.el("select", {});
    for (const v of s.enum || [s.const]) input.append(MDS.el("option", { value: v, text: v }));
    input.value = holder[key];
  } else if (s.type === "boolean") {
    input = MDS.el("input", { type: "checkbox" }); input.checked = !!holder[key];
  } else if (s.type === "number" || s.type === "integer") {
    input = MDS.el("input", { type: "number", step: "any" });
    input.value = holder[key] == null ? "" : holder[key];
  } else {
    input = MDS.el("input", { type: "text" }); input.value = holder[key] == null ? "" : holder[key];
  }
  input.setAttribute("data-field", label);
  input.addEventListener("change", () => {
    let v;
    if (s.type === "boolean") v = input.checked;
    else if (s.type === "number" || s.type === "integer") v = input.value === "" ? (nullable ? null : 0) : Number(input.value);
    else v = input.value === "" && nullable ? null : input.value;
    holder[key] = v; onChange();
  });
  wrap.append(input);
  return wrap;
};
