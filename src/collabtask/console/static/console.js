// collabtask operator console: plain JS, no build step, no network beyond this server.
// The server pushes {type: "world"} frames on /ws; commands go to /api/* as JSON POSTs, each
// with a request id so that a repeated click is one command.  Panels are keyed and updated in
// place: an element under the pointer or holding focus is never replaced by a frame.
"use strict";

const STATES = ["offered", "soliciting", "assigned", "executing", "done", "failed", "retracted"];
const $ = (sel) => document.querySelector(sel);

const ui = {
  world: null,
  cfg: null,
  templates: [],
  messageTypes: [],
  typesOn: new Set(),
  target: null,          // {lat, lon} placed on the map
  modifying: null,       // group being modified
  selected: null,        // executable task id "group/i"
  costs: null,
  costsKey: "",
  requestId: "",         // the pending inject/modify's id: a double click sends it twice, once acted on
  inflight: false,
  announced: 0,          // highest alert seq announced
  cards: new Map(),
  alertEls: new Map(),
  rows: [],
};

// ------------------------------------------------------------------ helpers

function newId() {
  return (window.crypto && crypto.randomUUID) ? crypto.randomUUID() : `r${Date.now()}${Math.random().toString(16).slice(2)}`;
}
function pad(n, w = 2) { return String(n).padStart(w, "0"); }
// One time format everywhere: the mission clock (T+HH:MM:SS, whole seconds) plus UTC.
function fmtClock(t) {
  if (t == null || !isFinite(t)) return "—";
  const neg = t < 0, s = Math.floor(Math.abs(t));
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), sec = s % 60;
  return `T${neg ? "−" : "+"}${pad(h)}:${pad(m)}:${pad(sec)}`;
}
function fmtUTC(t) {
  const epoch = ui.world && ui.world.clock.epoch;
  if (t == null || epoch == null) return "";
  const d = new Date((epoch + Math.floor(t)) * 1000);
  return `${pad(d.getUTCHours())}:${pad(d.getUTCMinutes())}:${pad(d.getUTCSeconds())}Z`;
}
function fmtTime(t) { const u = fmtUTC(t); return u ? `${fmtClock(t)} (${u})` : fmtClock(t); }
function fmtBearing(b) { return b == null ? "" : `${pad(((Math.round(b) % 360) + 360) % 360, 3)}°T`; }
function fmtLatLon(lat, lon) {
  return `${Math.abs(lat).toFixed(5)}°${lat < 0 ? "S" : "N"} ${Math.abs(lon).toFixed(5)}°${lon < 0 ? "W" : "E"}`;
}
function setText(el, text) { if (el.textContent !== text) el.textContent = text; }
function setAttr(el, k, v) { if (el.getAttribute(k) !== v) el.setAttribute(k, v); }
function el(tag, cls, text) { const e = document.createElement(tag); if (cls) e.className = cls; if (text != null) e.textContent = text; return e; }
function svgEl(tag, attrs, parent) {
  const e = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}
async function post(path, body) {
  const r = await fetch(path, { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body) });
  const data = await r.json().catch(() => ({ error: `HTTP ${r.status}` }));
  if (!r.ok) throw new Error(data.error || `HTTP ${r.status}`);
  return data;
}
function findGroup(gid) { return ui.world ? ui.world.tasks.find((g) => g.group === gid) : null; }
function findPart(id) {
  if (!ui.world) return null;
  for (const g of ui.world.tasks) for (const p of g.tasks) if (p.id === id) return p;
  return null;
}
function roleName(id) { const p = findPart(id); return p ? p.name : id.split("/").pop(); }
function partName(id) {
  const [gid] = id.split("/");
  const g = findGroup(gid), p = findPart(id);
  return p && g ? `${p.name} of ${g.mission}` : id;
}

// ------------------------------------------------------------------ missions panel (keyed)

function makeCard(g) {
  const card = el("article", "task-card");
  card.dataset.group = g.group;
  const head = el("div", "head");
  head.append(el("span", "name"), el("span", "chip"), el("span", "gid muted", g.group));
  const meta = el("div", "meta");
  const parts = el("div", "parts");
  const actions = el("div", "actions");
  const modify = el("button", "small modify-btn", "Modify");
  modify.type = "button"; modify.dataset.group = g.group;
  const retract = el("button", "small danger retract-btn", "Retract");
  retract.type = "button"; retract.dataset.group = g.group;
  actions.append(modify, retract);
  card.append(head, meta, parts, actions);
  return card;
}

function makePart(p) {
  const row = el("div", "part");
  row.dataset.task = p.id;
  row.tabIndex = 0;
  row.setAttribute("role", "button");
  const role = el("span", "role", p.name);
  role.style.color = ROLE_COLORS[p.index % ROLE_COLORS.length];
  row.append(role, el("span", "chip"), el("span", "who"));
  return row;
}

function partText(p) {
  if (p.state === "failed") return p.given_up ? `gave up: ${p.failed}` : `no feasible plan${p.failed ? ": " + p.failed : ""}`;
  let s = p.assignee ? `${p.assignee} · ${fmtClock(p.time)} · ${fmtBearing(p.bearing)}` : "unassigned";
  if (p.relaxed && p.relaxed.length) s += ` · relaxed: ${p.relaxed.join("; ")}`;
  if (p.challenged != null && p.state === "soliciting") s += " · challenged";
  return s;
}

function renderTasks(world) {
  const box = $("#tasks");
  const showFinished = $("#show-finished").checked;
  let visible = 0;
  for (const g of world.tasks) {
    let card = ui.cards.get(g.group);
    if (!card) {
      card = makeCard(g);
      ui.cards.set(g.group, card);
      box.prepend(card);  // newest on top; an existing card never moves
    }
    const finished = g.finished_at != null;
    const hide = finished && !showFinished && world.now - g.finished_at >= FINISHED_FADE;
    card.classList.toggle("hidden", hide);
    if (!hide) visible++;
    setAttr(card, "data-state", g.state);
    card.classList.toggle("selected", !!ui.selected && ui.selected.startsWith(g.group + "/"));
    setText(card.querySelector(".name"), g.mission);
    const chip = card.querySelector(".head .chip");
    setText(chip, g.state); setAttr(chip, "class", `chip ${g.state}`);
    const lead = g.lead ? `lead ${g.lead}${g.lead_lost ? " (lost)" : ""}` : "no lead yet";
    setText(card.querySelector(".meta"), `${lead} · epoch ${g.epoch} · v${g.version} · injected ${fmtTime(g.injected_at)}`);
    card.querySelector(".meta").classList.toggle("lost", !!g.lead_lost);
    const parts = card.querySelector(".parts");
    for (const p of g.tasks) {
      let row = parts.querySelector(`.part[data-task="${CSS.escape(p.id)}"]`);
      if (!row) { row = makePart(p); parts.append(row); }
      setAttr(row, "data-state", p.state);
      row.classList.toggle("selected", ui.selected === p.id);
      const c = row.querySelector(".chip");
      setText(c, p.state); setAttr(c, "class", `chip ${p.state}`);
      setText(row.querySelector(".who"), partText(p));
    }
    const canAct = !finished && g.state !== "retracted";
    card.querySelector(".actions").classList.toggle("hidden", !canAct);
    const rb = card.querySelector(".retract-btn");
    if (!rb.dataset.inflight) rb.disabled = !canAct;
  }
  for (const [gid, card] of ui.cards) if (!world.tasks.some((g) => g.group === gid)) { card.remove(); ui.cards.delete(gid); }
  setText($("#task-count"), world.tasks.length ? `(${visible} shown of ${world.tasks.length})` : "");
  const empty = box.querySelector(".empty");
  if (empty) empty.classList.toggle("hidden", world.tasks.length > 0);
}

// ------------------------------------------------------------------ alerts (keyed, merged, acknowledged)

function alertText(a) {
  const what = [a.mission, a.role].filter(Boolean).join(" · ");
  return `${what ? what + ": " : ""}${a.detail}`;
}

function renderAlerts(world) {
  const box = $("#alerts");
  let unacked = 0, critical = 0;
  for (const a of world.alerts) {
    let row = ui.alertEls.get(a.id);
    if (!row) {
      row = el("div", "alert");
      row.dataset.id = a.id; row.dataset.kind = a.kind;
      row.dataset.group = a.group; row.dataset.index = String(a.index);
      const body = el("div", "alert-body");
      body.tabIndex = 0; body.setAttribute("role", "button");
      body.append(el("span", "kind", a.kind), el("span", "when"), el("span", "count"), el("div", "detail"));
      const ack = el("button", "small ack-btn", "Acknowledge");
      ack.type = "button"; ack.dataset.id = a.id;
      row.append(body, ack);
      ui.alertEls.set(a.id, row);
      box.prepend(row);
    }
    setAttr(row, "class", `alert ${a.kind} ${a.severity}${a.acked ? " acked" : ""}`);
    setText(row.querySelector(".when"), fmtTime(a.last));
    setText(row.querySelector(".count"), a.count > 1 ? `×${a.count} since ${fmtClock(a.first)}` : "");
    setText(row.querySelector(".detail"), alertText(a));
    const ack = row.querySelector(".ack-btn");
    ack.disabled = a.acked;
    setText(ack, a.acked ? "Acknowledged" : "Acknowledge");
    if (!a.acked) { unacked++; if (a.severity === "critical") critical++; }
    if (a.seq > ui.announced && !a.acked) {
      ui.announced = a.seq;
      if (a.severity === "critical") setText($("#announce"), `${a.kind}: ${alertText(a)}`);
    }
  }
  const empty = box.querySelector(".empty");
  if (empty) empty.classList.toggle("hidden", world.alerts.length > 0);
  const b = $("#alert-badge");
  setText(b, unacked ? `${unacked} alert${unacked > 1 ? "s" : ""}` : "no alerts");
  b.classList.toggle("hot", critical > 0);
  b.classList.toggle("warn", unacked > 0 && critical === 0);
  setText($("#alert-count"), world.alerts.length ? `(${unacked} new)` : "");
}

// ------------------------------------------------------------------ timeline (append-only rows)

function rowVisible(r) {
  if (!ui.typesOn.has(r.type)) return false;
  const f = $("#filter-task").value;
  if (!f) return true;
  const [g, i] = f.split("/");
  if (r.group !== g) return false;
  return i === undefined || !r.indices.length || r.indices.includes(Number(i));
}

function appendTimeline(rows) {
  const body = $("#timeline tbody");
  for (const r of rows) {
    const tr = document.createElement("tr");
    tr.className = `msg${r.type === "Challenge" ? " hot" : ""}`;
    tr.dataset.type = r.type; tr.dataset.group = r.group;
    tr._row = r;
    const t = el("td", "t", fmtClock(r.t)); t.title = fmtTime(r.t);
    const ty = el("td"); ty.append(el("span", `mtype ${r.type}`, r.type));
    tr.append(t, el("td", "utc", fmtUTC(r.t)), ty, el("td", "who", `${r.from} → ${r.to}`), el("td", "summary", r.summary));
    tr.hidden = !rowVisible(r);
    body.append(tr);
    ui.rows.push(tr);
  }
  while (ui.rows.length > 600) ui.rows.shift().remove();
  if (rows.length && $("#follow").checked) { const box = $("#timeline"); box.scrollTop = box.scrollHeight; }
}
function refilterTimeline() { for (const tr of ui.rows) tr.hidden = !rowVisible(tr._row); }

function renderTaskFilter(world) {
  const sel = $("#filter-task");
  for (const g of world.tasks) {
    if (sel.querySelector(`option[value="${CSS.escape(g.group)}"]`)) continue;
    sel.append(new Option(g.mission, g.group));
    for (const p of g.tasks) sel.append(new Option(`  ${g.mission} · ${p.name}`, p.id));
  }
}
function renderTypeFilters() {
  const box = $("#filter-types");
  if (!box.children.length) {
    for (const t of ui.messageTypes) {
      const b = el("button", "type-toggle", t);
      b.type = "button"; b.dataset.type = t;
      box.append(b);
    }
  }
  for (const b of box.children) { const on = ui.typesOn.has(b.dataset.type); b.classList.toggle("on", on); setAttr(b, "aria-pressed", String(on)); }
}

// ------------------------------------------------------------------ cost heatmaps

const VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
function colour(u) {
  u = Math.max(0, Math.min(1, u)) * (VIRIDIS.length - 1);
  const i = Math.min(Math.floor(u), VIRIDIS.length - 2), f = u - i;
  return `rgb(${VIRIDIS[i].map((a, j) => Math.round(a + f * (VIRIDIS[i + 1][j] - a))).join(",")})`;
}
function trueOf(h) { return ((90 - h) % 360 + 360) % 360; }

function selectTask(id) {
  ui.selected = id;
  ui.costsKey = "";
  const [g] = id.split("/");
  CMap.selectedGroup = g;
  const sel = $("#filter-task");
  if ([...sel.options].some((o) => o.value === g)) { sel.value = g; refilterTimeline(); }
  if (ui.world) { renderTasks(ui.world); drawMap(ui.world); }
  document.body.dataset.selected = id;
  loadCosts();
}

async function loadCosts() {
  const id = ui.selected;
  if (!id || !ui.world) return;
  const bidders = ui.world.costs[id] || [];
  const part = findPart(id);
  const key = `${id}|${bidders.join(",")}|${part ? part.assignee + part.time + part.heading : ""}`;
  if (key === ui.costsKey) return;
  ui.costsKey = key;
  const r = await fetch(`/api/costs?task=${encodeURIComponent(id)}`);
  ui.costs = r.ok ? await r.json() : null;
  renderCosts();
}

function renderCosts() {
  const box = $("#costs");
  const part = findPart(ui.selected);
  setText($("#costs-title"), part ? `— ${partName(ui.selected)}` : "");
  const c = ui.costs;
  box.textContent = "";
  if (!c || !Object.keys(c.bidders).length) {
    box.append(el("div", "muted empty", ui.selected ? "No bids heard for this task yet." : "Select a task to see each bidder's cost over time and bearing."));
    return;
  }
  const ti = Math.max(0, c.axes.findIndex((a) => a.name === "time"));
  const ax = c.axes[ti], ay = c.axes.length > 1 ? c.axes[1 - ti] : { name: "", start: 0, step: 1, count: 1 };
  const cell = { w: Math.max(6, Math.min(11, Math.floor(230 / ax.count))), h: Math.max(6, Math.min(10, Math.floor(80 / ay.count))) };
  let lo = Infinity, hi = -Infinity;
  for (const rows of Object.values(c.bidders)) for (const row of rows) for (const v of row) if (v != null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (!isFinite(lo)) { lo = 0; hi = 1; }
  const award = c.award;
  const chosen = award && award.values ? {
    xi: award.values[ax.name] != null ? Math.round((award.values[ax.name] - ax.start) / ax.step) : null,
    yi: ay.name && award.values[ay.name] != null ? ((Math.round((award.values[ay.name] - ay.start) / ay.step) % ay.count) + ay.count) % ay.count : 0,
  } : null;
  const left = 40, top = 4, bottom = 18;
  const W = left + ax.count * cell.w + 4, H = top + ay.count * cell.h + bottom;
  const names = Object.keys(c.bidders).sort((a, b) => (award && a === award.vehicle ? -1 : award && b === award.vehicle ? 1 : a.localeCompare(b)));
  const inChosen = chosen && chosen.xi != null && chosen.xi >= 0 && chosen.xi < ax.count;
  for (const bidder of names) {
    const grid = c.bidders[bidder];
    const val = (xi, yi) => (ti === 0 ? grid[xi][yi] : grid[yi][xi]);
    const win = award && award.vehicle === bidder;
    let best = Infinity;
    for (const row of grid) for (const v of row) if (v != null) best = Math.min(best, v);
    const div = el("div", `heatmap${win ? " winner" : ""}`);
    div.dataset.bidder = bidder;
    const at = inChosen ? val(chosen.xi, chosen.yi) : null;
    const title = el("div", "hm-title");
    const who = el("span"); who.append(el("b", null, bidder), document.createTextNode(win ? " — winner" : ""));
    title.append(who, el("span", "muted", `min ${isFinite(best) ? best.toFixed(1) : "—"}${at != null && win ? ` · chosen ${at.toFixed(1)}` : ""}`));
    div.append(title);
    const svg = svgEl("svg", { width: W, height: H, viewBox: `0 0 ${W} ${H}`, role: "img", "aria-label": `${bidder}'s cost over time and bearing` });
    for (let xi = 0; xi < ax.count; xi++) {
      for (let yi = 0; yi < ay.count; yi++) {
        const v = val(xi, yi);
        const r = svgEl("rect", { x: left + xi * cell.w, y: top + (ay.count - 1 - yi) * cell.h, width: cell.w - 1, height: cell.h - 1,
          fill: v == null ? "#262c34" : colour(hi > lo ? (v - lo) / (hi - lo) : 0.5) }, svg);
        svgEl("title", {}, r).textContent = `${fmtClock(ax.start + xi * ax.step)}${ay.name ? `, ${fmtBearing(trueOf(ay.start + yi * ay.step))}` : ""}: ${v == null ? "infeasible" : v.toFixed(2)}`;
      }
    }
    for (let yi = 0; yi < ay.count; yi += ay.count > 8 ? 2 : 1) {
      svgEl("text", { x: left - 3, y: top + (ay.count - 1 - yi) * cell.h + cell.h - 2, "text-anchor": "end" }, svg).textContent = ay.name ? fmtBearing(trueOf(ay.start + yi * ay.step)) : "";
    }
    const every = Math.max(1, Math.ceil(ax.count / 5), Math.ceil(56 / cell.w));
    for (let xi = 0; xi < ax.count; xi += every) {
      svgEl("text", { x: left + xi * cell.w, y: H - 5 }, svg).textContent = fmtClock(ax.start + xi * ax.step).slice(2);
    }
    if (inChosen) {
      svgEl("rect", { class: win ? "chosen" : "chosen-other", x: left + chosen.xi * cell.w - 1.5, y: top + (ay.count - 1 - chosen.yi) * cell.h - 1.5,
        width: cell.w + 2, height: cell.h + 2, fill: "none", stroke: win ? "#ff4d4d" : "#ffffff", "stroke-width": win ? 2.5 : 1, "stroke-dasharray": win ? "" : "2 2" }, svg);
    }
    div.append(svg);
    box.append(div);
  }
  const scale = el("div", "scale");
  const bar = el("span", "bar"); bar.style.background = `linear-gradient(90deg,${[0, 0.25, 0.5, 0.75, 1].map(colour).join(",")})`;
  const grey = el("span", "bar"); grey.style.cssText = "width:12px;background:#262c34";
  scale.append(el("span", null, `cost ${lo.toFixed(1)}`), bar, el("span", null, hi.toFixed(1)), grey, el("span", null, "infeasible"));
  if (award) scale.append(el("span", null, `· chosen: ${award.vehicle} ${award.values.time != null ? fmtClock(award.values.time) : ""} ${award.values.heading != null ? fmtBearing(trueOf(award.values.heading)) : ""}`));
  box.append(scale);
}

// ------------------------------------------------------------------ inject / modify form

function renderTemplates() {
  const sel = $("#template-select");
  sel.textContent = "";
  const comp = document.createElement("optgroup"); comp.label = "missions (templates)";
  const single = document.createElement("optgroup"); single.label = "single tasks";
  for (const t of ui.templates) (t.composite ? comp : single).append(new Option(t.name, t.name));
  sel.append(comp, single);
  describeTemplate();
}
function describeTemplate() {
  const t = ui.templates.find((x) => x.name === $("#template-select").value);
  const desc = t ? `${t.description}${t.composite ? " — roles: " + t.roles.map((r) => r.name).join(", ") : ""}` : "";
  setText($("#template-desc"), desc);
  $("#template-desc").title = desc;
  ui.requestId = newId();
}
function renderParams() {
  const box = $("#extra-params");
  for (const p of ui.cfg.params) {
    if (document.querySelector(`[data-param="${p.name}"]`)) continue;
    const id = `param-${p.name}`;
    const lab = el("label", null, p.name.replace(/_/g, " ")); lab.htmlFor = id; lab.title = p.description;
    const inp = el("input"); inp.id = id; inp.type = "number"; inp.dataset.param = p.name; inp.placeholder = "default"; inp.step = "any";
    inp.title = p.description;
    box.append(lab, inp);
  }
}
function formParams() {
  const out = {};
  for (const inp of document.querySelectorAll("[data-param]")) if (inp.value !== "") out[inp.dataset.param] = Number(inp.value);
  return out;
}

function renderInject() {
  const panel = $("#inject-panel");
  panel.classList.toggle("modifying", !!ui.modifying);
  const g = ui.modifying ? findGroup(ui.modifying) : null;
  setText($("#inject-title"), ui.modifying ? `Modify ${g ? g.mission : ui.modifying}` : "New mission");
  const t = ui.target;
  setText($("#target-readout"), t ? `target ${fmtLatLon(t.lat, t.lon)}` : ui.modifying ? "Same place, or click a new location on the map." : "No target yet: press Place target, then click the map.");
  const btn = $("#inject-btn");
  btn.disabled = ui.inflight || !(t || ui.modifying);
  setText(btn, ui.inflight ? (ui.modifying ? "Modifying…" : "Injecting…") : ui.modifying ? "Modify" : "Inject");
  btn.setAttribute("aria-busy", String(ui.inflight));
  $("#cancel-btn").classList.toggle("hidden", !(t || ui.modifying));
  showPending(t, !!ui.modifying);
  const place = $("#place-btn");
  place.setAttribute("aria-pressed", String(CMap.placing));
  place.classList.toggle("primary", CMap.placing);
  setText($("#map-hint"), CMap.placing ? "Placement mode: click the map (or Enter with the map focused) to place the target; drag still pans." : "");
}

function showError(msg) { const e = $("#inject-error"); setText(e, msg || ""); e.classList.toggle("hidden", !msg); }

function place(latlng) {
  showError("");
  if (!insideArea(latlng.lat, latlng.lng)) { showError(`${fmtLatLon(latlng.lat, latlng.lng)} is outside the operating area`); return; }
  ui.target = { lat: +latlng.lat.toFixed(7), lon: +latlng.lng.toFixed(7) };
  ui.requestId = newId();
  renderInject();
}

async function submit(ev) {
  if (ev) ev.preventDefault();
  if (ui.inflight) return;  // the button is disabled too; a fast double click is one command
  showError("");
  const body = { template: $("#template-select").value, params: formParams(), request_id: ui.requestId };
  if (ui.target) { body.lat = ui.target.lat; body.lon = ui.target.lon; }
  ui.inflight = true; renderInject();
  try {
    if (ui.modifying) {
      await post("/api/modify", { ...body, group: ui.modifying });
    } else {
      const r = await post("/api/inject", body);
      ui.selected = `${r.group}/0`; CMap.selectedGroup = r.group; ui.costsKey = "";
    }
    ui.target = null; ui.modifying = null; ui.requestId = newId();
    setPlacing(false);
  } catch (err) { showError(err.message); } finally { ui.inflight = false; renderInject(); }
}

async function retract(btn) {
  if (btn.dataset.inflight) return;
  btn.dataset.inflight = "1"; btn.disabled = true; setText(btn, "Retracting…");
  try { await post("/api/retract", { group: btn.dataset.group, request_id: `retract:${btn.dataset.group}` }); }
  catch (err) { showError(err.message); }
  finally { delete btn.dataset.inflight; setText(btn, "Retract"); if (ui.world) renderTasks(ui.world); }
}

function cancel() { ui.target = null; ui.modifying = null; showError(""); setPlacing(false); renderInject(); }

// ------------------------------------------------------------------ files: drop to create missions, export the plan

async function importFile(file) {
  if (!ui.cfg.missions) { showError("Mission files need collabtask.missions, which this build does not have."); return; }
  const text = await file.text();
  try {
    const r = await post("/api/import", { filename: file.name, text, template: $("#template-select").value, request_id: newId() });
    setText($("#map-hint"), `${file.name}: ${r.groups.length} mission(s) injected${r.refused.length ? `, ${r.refused.length} refused (${r.refused[0].error})` : ""}`);
  } catch (err) { showError(`${file.name}: ${err.message}`); }
}
async function download(url, name) {
  const r = await fetch(url);
  if (!r.ok) { const d = await r.json().catch(() => ({})); showError(d.error || `HTTP ${r.status}`); return; }
  const blob = await r.blob();
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}
async function exportPlan(fmt) {
  if (fmt !== "plan") { await download(`/api/export?format=${fmt}`, "collabtask-plan.geojson"); return; }
  // A QGroundControl .plan is one vehicle's mission: one file per vehicle in the plan.
  const r = await fetch("/api/export?format=plan-vehicles");
  const { vehicles = [] } = r.ok ? await r.json() : {};
  if (!vehicles.length) { showError("no awarded plan to export yet"); return; }
  for (const v of vehicles) {
    await download(`/api/export?format=plan&vehicle=${encodeURIComponent(v)}`, `collabtask-${v}.plan`);
  }
}

// ------------------------------------------------------------------ frames

function onFrame(world) {
  ui.world = world;
  setText($("#clock"), fmtClock(world.now));
  setText($("#utc"), fmtUTC(world.now) || "UTC unknown");
  const origin = ui.cfg.origin.declared ? "" : " · no team origin declared: (0, 0) drawn at the default (--origin)";
  setText($("#title"), `${world.clock.title || ""} · operator node ${world.clock.node || ""}${origin}`);
  const pb = $("#pause-btn");
  setText(pb, world.clock.paused ? "Resume" : "Pause");
  pb.classList.toggle("primary", !!world.clock.paused);
  $("#controls").classList.toggle("hidden", !world.clock.controllable);
  const sp = $("#speed-select");
  if (document.activeElement !== sp) sp.value = String(world.clock.speed);
  drawMap(world);
  renderTasks(world);
  renderTaskFilter(world);
  if (world.timeline.length) appendTimeline(world.timeline);
  renderAlerts(world);
  if (ui.modifying || ui.target) renderInject();
  if (ui.selected) loadCosts();
  document.body.dataset.now = String(world.now);
  document.body.dataset.frames = String(Number(document.body.dataset.frames || 0) + 1);
}

function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  ws.onopen = () => { const c = $("#conn"); c.textContent = "live"; c.className = "conn up"; };
  ws.onclose = () => { const c = $("#conn"); c.textContent = "offline"; c.className = "conn down"; setTimeout(connect, 1000); };
  ws.onmessage = (ev) => { const m = JSON.parse(ev.data); if (m.type === "world") onFrame(m); };
}

// ------------------------------------------------------------------ wiring

function typing(ev) { return ev.target.closest && ev.target.closest("input, select, textarea"); }

function wire() {
  $("#inject-form").addEventListener("submit", submit);
  $("#template-select").addEventListener("change", describeTemplate);
  $("#inject-form").addEventListener("input", () => { ui.requestId = newId(); });
  $("#cancel-btn").addEventListener("click", cancel);
  $("#place-btn").addEventListener("click", () => { setPlacing(!CMap.placing); renderInject(); });
  $("#fit-btn").addEventListener("click", () => { if (ui.world) fitActive(ui.world); });
  $("#show-finished").addEventListener("change", () => { if (ui.world) { drawMap(ui.world); renderTasks(ui.world); } });
  const activate = (ev, fn) => { if (ev.type === "click" || ev.key === "Enter" || ev.key === " ") { if (ev.type !== "click") ev.preventDefault(); fn(); } };
  for (const type of ["click", "keydown"]) {
    $("#tasks").addEventListener(type, (ev) => {
      const rb = ev.target.closest(".retract-btn"), mb = ev.target.closest(".modify-btn"), part = ev.target.closest(".part");
      if (type === "click" && rb) retract(rb);
      else if (type === "click" && mb) {
        ui.modifying = mb.dataset.group; ui.target = null; ui.requestId = newId();
        const g = findGroup(ui.modifying);
        if (g) $("#template-select").value = g.template;
        setPlacing(true); describeTemplate(); renderInject();
      } else if (part && !rb && !mb) activate(ev, () => selectTask(part.dataset.task));
    });
    $("#alerts").addEventListener(type, (ev) => {
      const ack = ev.target.closest(".ack-btn"), body = ev.target.closest(".alert-body");
      if (type === "click" && ack) post("/api/ack", { alerts: [ack.dataset.id] }).catch((e) => showError(e.message));
      else if (body) {
        const a = body.parentElement;
        if (a.dataset.group) activate(ev, () => selectTask(`${a.dataset.group}/${Math.max(0, Number(a.dataset.index))}`));
      }
    });
  }
  $("#ack-all").addEventListener("click", () => post("/api/ack", {}).catch((e) => showError(e.message)));
  $("#alert-badge").addEventListener("click", () => { const first = $("#alerts .alert:not(.acked) .alert-body"); (first || $("#ack-all")).focus(); });
  $("#pause-btn").addEventListener("click", () => post("/api/control", { paused: !(ui.world && ui.world.clock.paused) }).catch((e) => showError(e.message)));
  $("#speed-select").addEventListener("change", (ev) => post("/api/control", { speed: Number(ev.target.value) }).catch((e) => showError(e.message)));
  $("#filter-task").addEventListener("change", refilterTimeline);
  $("#filter-types").addEventListener("click", (ev) => {
    const t = ev.target.closest(".type-toggle");
    if (!t) return;
    if (ui.typesOn.has(t.dataset.type)) ui.typesOn.delete(t.dataset.type); else ui.typesOn.add(t.dataset.type);
    renderTypeFilters(); refilterTimeline();
  });
  $("#export-plan").addEventListener("click", () => exportPlan("plan"));
  $("#export-geojson").addEventListener("click", () => exportPlan("geojson"));
  const pane = $("#map-pane");
  pane.addEventListener("dragover", (ev) => { ev.preventDefault(); pane.classList.add("dropping"); });
  pane.addEventListener("dragleave", () => pane.classList.remove("dropping"));
  pane.addEventListener("drop", (ev) => {
    ev.preventDefault(); pane.classList.remove("dropping");
    for (const f of ev.dataTransfer.files) importFile(f);
  });
  document.addEventListener("keydown", (ev) => {
    if (ev.key === "Escape") cancel();
    if (typing(ev) || ev.ctrlKey || ev.metaKey || ev.altKey) return;
    if (ev.key === " " && ev.target === document.body) { ev.preventDefault(); $("#pause-btn").click(); }
    if (ev.key === "t" || ev.key === "T") { setPlacing(!CMap.placing); renderInject(); }
    if ((ev.key === "f" || ev.key === "F") && ui.world) fitActive(ui.world);
  });
}

async function init() {
  const [cfg, tpl] = await Promise.all([fetch("/api/config").then((r) => r.json()), fetch("/api/templates").then((r) => r.json())]);
  ui.cfg = cfg;
  ui.templates = tpl.templates;
  ui.messageTypes = tpl.message_types;
  ui.typesOn = new Set(ui.messageTypes.filter((t) => t !== "BidAck"));
  initMap(cfg, { place, select: selectTask });
  wire();
  renderTemplates(); renderParams(); renderTypeFilters(); renderInject();
  $("#export-plan").classList.toggle("hidden", !cfg.missions);
  $("#export-geojson").classList.toggle("hidden", !cfg.missions);
  connect();
}

init();
