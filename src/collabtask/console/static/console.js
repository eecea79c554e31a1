// collabtask operator console: plain JS + SVG, no build step, no network beyond this server.
// The server pushes {type: "world"} frames on /ws; commands go to /api/* as JSON POSTs.
"use strict";

const NS = "http://www.w3.org/2000/svg";
const ROLE_COLORS = ["#56ccf2", "#f2994a", "#6fcf97", "#bb6bd9", "#f2c94c", "#eb5757", "#9b51e0", "#2dd4bf"];
const STATES = ["offered", "soliciting", "assigned", "executing", "done", "failed", "retracted"];
const $ = (sel) => document.querySelector(sel);

const ui = {
  world: null,
  templates: [],
  messageTypes: [],
  typesOn: new Set(),
  timeline: [],
  alerts: [],
  target: null,          // {x, y} placed by a click
  modifying: null,       // group being modified
  selected: null,        // executable task id "group/i"
  costs: null,           // last /api/costs answer for `selected`
  costsKey: "",
  view: null,            // {x0, y0, k, w, h}
  fitKey: "",
};

// ------------------------------------------------------------------ helpers

function esc(s) {
  return String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
}
function fmtClock(t) {
  const m = Math.floor(t / 60), s = t - 60 * m;
  return `T+${String(m).padStart(2, "0")}:${s.toFixed(1).padStart(4, "0")}`;
}
function fmtT(t) { return t == null ? "—" : `${t.toFixed(1)} s`; }
function fmtH(h) { return h == null ? "" : `${Math.round(h)}°`; }
function shortGroup(g) { return g.length > 22 ? g.slice(0, 22) + "…" : g; }
async function post(path, body) {
  const r = await fetch(path, { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body) });
  const data = await r.json().catch(() => ({ error: `HTTP ${r.status}` }));
  if (!r.ok) throw new Error(data.error || `HTTP ${r.status}`);
  return data;
}
function svgEl(tag, attrs, parent) {
  const e = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

// ------------------------------------------------------------------ map geometry

function fitView(world) {
  const svg = $("#map");
  const w = svg.clientWidth || 800, h = svg.clientHeight || 600;
  const pts = [];
  for (const v of world.vehicles) { pts.push([v.x, v.y]); for (const p of v.trail) pts.push(p); }
  for (const g of world.tasks) pts.push([g.x, g.y]);
  if (ui.target) pts.push([ui.target.x, ui.target.y]);
  if (!pts.length) pts.push([0, 0]);
  let [minx, miny, maxx, maxy] = [Infinity, Infinity, -Infinity, -Infinity];
  for (const [x, y] of pts) { minx = Math.min(minx, x); maxx = Math.max(maxx, x); miny = Math.min(miny, y); maxy = Math.max(maxy, y); }
  // Keep the current view while everything fits in it: a map that rescales every frame is unusable.
  const v = ui.view;
  if (v && v.w === w && v.h === h) {
    const inside = (x, y) => { const [sx, sy] = toScreen(x, y); return sx > 20 && sy > 20 && sx < w - 20 && sy < h - 20; };
    if (inside(minx, miny) && inside(maxx, maxy)) return;
  }
  const pad = 0.18;
  const spanx = Math.max(maxx - minx, 1500), spany = Math.max(maxy - miny, 1500);
  const cx = (minx + maxx) / 2, cy = (miny + maxy) / 2;
  const k = Math.min(w / (spanx * (1 + 2 * pad)), h / (spany * (1 + 2 * pad)));
  ui.view = { x0: cx - w / 2 / k, y0: cy - h / 2 / k, k, w, h };
}
function toScreen(x, y) { const v = ui.view; return [(x - v.x0) * v.k, v.h - (y - v.y0) * v.k]; }
function toWorld(sx, sy) { const v = ui.view; return [sx / v.k + v.x0, (v.h - sy) / v.k + v.y0]; }

// ------------------------------------------------------------------ map drawing

function drawMap(world) {
  fitView(world);
  const svg = $("#map");
  const v = ui.view;
  svg.setAttribute("viewBox", `0 0 ${v.w} ${v.h}`);
  svg.textContent = "";
  // grid every 500 m or 1 km, labelled in km
  const span = v.w / v.k;
  const step = span > 12000 ? 2000 : span > 5000 ? 1000 : 500;
  const g = svgEl("g", {}, svg);
  const [wx0, wy1] = toWorld(0, 0), [wx1, wy0] = toWorld(v.w, v.h);
  for (let x = Math.ceil(wx0 / step) * step; x <= wx1; x += step) {
    const [sx] = toScreen(x, 0);
    svgEl("line", { x1: sx, y1: 0, x2: sx, y2: v.h, class: "grid-line" }, g);
    svgEl("text", { x: sx + 3, y: v.h - 4, class: "grid-label" }, g).textContent = `${(x / 1000).toFixed(step < 1000 ? 1 : 0)} km`;
  }
  for (let y = Math.ceil(wy0 / step) * step; y <= wy1; y += step) {
    const [, sy] = toScreen(0, y);
    svgEl("line", { x1: 0, y1: sy, x2: v.w, y2: sy, class: "grid-line" }, g);
    svgEl("text", { x: 4, y: sy - 3, class: "grid-label" }, g).textContent = `${(y / 1000).toFixed(step < 1000 ? 1 : 0)} km`;
  }
  drawTargets(svg, world);
  drawVehicles(svg, world);
  if (ui.target) {
    const [sx, sy] = toScreen(ui.target.x, ui.target.y);
    const p = svgEl("g", { id: "pending-target", transform: `translate(${sx},${sy})` }, svg);
    svgEl("circle", { r: 14, fill: "none", stroke: "#f2c94c", "stroke-width": 2, "stroke-dasharray": "4 3" }, p);
    svgEl("path", { d: "M-20 0H-8M8 0H20M0 -20V-8M0 8V20", stroke: "#f2c94c", "stroke-width": 2 }, p);
    svgEl("text", { x: 18, y: -14, class: "target-label" }, p).textContent = ui.modifying ? "move here?" : "new target";
  }
}

function drawTargets(svg, world) {
  const layer = svgEl("g", { id: "targets" }, svg);
  const corridorLen = 90; // px
  for (const grp of world.tasks) {
    const [sx, sy] = toScreen(grp.x, grp.y);
    const dead = grp.state === "retracted";
    const tg = svgEl("g", { class: "target", "data-group": grp.group, "data-state": grp.state, opacity: dead ? 0.45 : 1 }, layer);
    // corridors: the approach each assignee flies, drawn inbound along the awarded heading
    grp.tasks.forEach((p, i) => {
      if (p.heading == null || dead) return;
      const col = ROLE_COLORS[i % ROLE_COLORS.length];
      const a = (p.heading * Math.PI) / 180;
      const ex = sx - corridorLen * Math.cos(a), ey = sy + corridorLen * Math.sin(a);
      const sel = ui.selected === p.id;
      const c = svgEl("g", { class: "corridor", "data-task": p.id, "data-state": p.state, cursor: "pointer" }, tg);
      svgEl("line", { x1: ex, y1: ey, x2: sx, y2: sy, stroke: col, "stroke-width": sel ? 14 : 10, "stroke-opacity": 0.22, "stroke-linecap": "round" }, c);
      svgEl("line", { x1: ex, y1: ey, x2: sx, y2: sy, stroke: col, "stroke-width": 2, "stroke-dasharray": p.state === "done" ? "" : "6 4" }, c);
      const mx = sx - 0.62 * corridorLen * Math.cos(a), my = sy + 0.62 * corridorLen * Math.sin(a);
      const deg = -p.heading;
      svgEl("path", { d: "M-6 -5L4 0L-6 5Z", fill: col, transform: `translate(${mx},${my}) rotate(${deg})` }, c);
      const lx = ex - 6 * Math.cos(a), ly = ey + 6 * Math.sin(a);
      const t = svgEl("text", { x: lx, y: ly + 3, class: "corridor-label", fill: col, "text-anchor": Math.cos(a) > 0.3 ? "end" : Math.cos(a) < -0.3 ? "start" : "middle" }, c);
      t.textContent = `${p.name} · ${p.assignee || "?"} · ${p.time != null ? p.time.toFixed(0) + "s" : ""}`;
      c.addEventListener("click", (ev) => { ev.stopPropagation(); selectTask(p.id); });
    });
    const color = `var(--${grp.state})`;
    svgEl("circle", { cx: sx, cy: sy, r: 11, fill: "none", stroke: color, "stroke-width": 2.5 }, tg);
    svgEl("circle", { cx: sx, cy: sy, r: 3, fill: color }, tg);
    if (grp.state === "soliciting" || grp.state === "offered") {
      const ring = svgEl("circle", { cx: sx, cy: sy, r: 11, fill: "none", stroke: color, "stroke-width": 1.5 }, tg);
      svgEl("animate", { attributeName: "r", values: "11;26", dur: "1.4s", repeatCount: "indefinite" }, ring);
      svgEl("animate", { attributeName: "opacity", values: "1;0", dur: "1.4s", repeatCount: "indefinite" }, ring);
    }
    const lbl = svgEl("text", { x: sx + 14, y: sy - 12, class: "target-label" }, tg);
    lbl.textContent = `${grp.template} — ${grp.state}`;
    tg.addEventListener("click", (ev) => { ev.stopPropagation(); selectTask(`${grp.group}/0`); });
  }
}

function vehicleShape(kind) {
  if (kind === "rotorcraft") return "M-7 -7L7 7M-7 7L7 -7M0 0m-4 0a4 4 0 1 0 8 0a4 4 0 1 0 -8 0";
  if (kind === "ground") return "M-7 -6H7V6H-7Z";
  return "M11 0L-8 -7L-4 0L-8 7Z"; // fixed-wing, ucav: an arrowhead pointing along the heading
}

function drawVehicles(svg, world) {
  const layer = svgEl("g", { id: "vehicles" }, svg);
  for (const v of world.vehicles) {
    const col = v.alive ? "#e6edf3" : "#6b7480";
    if (v.trail.length > 1) {
      const pts = v.trail.map(([x, y]) => toScreen(x, y).map((n) => n.toFixed(1)).join(",")).join(" ");
      svgEl("polyline", { points: pts + " " + toScreen(v.x, v.y).join(","), fill: "none", stroke: v.alive ? "#56ccf2" : "#4a525c", "stroke-opacity": 0.45, "stroke-width": 1.5 }, layer);
    }
    const [sx, sy] = toScreen(v.x, v.y);
    const g = svgEl("g", { class: "vehicle", "data-id": v.id, "data-alive": v.alive, transform: `translate(${sx},${sy})` }, layer);
    if (v.alive) {
      svgEl("path", { d: vehicleShape(v.kind), fill: v.task ? "#56ccf2" : col, stroke: "#0f1419", "stroke-width": 1, transform: `rotate(${-v.heading})` }, g);
    } else {
      svgEl("path", { d: "M-7 -7L7 7M-7 7L7 -7", stroke: "#eb5757", "stroke-width": 3 }, g);
    }
    svgEl("text", { x: 12, y: -6, class: "vehicle-label", fill: col }, g).textContent = v.id;
    const sub = svgEl("text", { x: 12, y: 6, class: "vehicle-sub" }, g);
    sub.textContent = v.alive ? `${v.kind}${v.task ? " → " + v.task.split("/").pop() : ""}` : "LOST";
    let tip = "";
    if (v.fuel != null && v.fuel_capacity) {
      const f = Math.max(0, Math.min(1, v.fuel / v.fuel_capacity));
      svgEl("rect", { x: 12, y: 10, width: 30, height: 4, fill: "#2a333f", rx: 1 }, g);
      svgEl("rect", { x: 12, y: 10, width: (30 * f).toFixed(1), height: 4, fill: f > 0.3 ? "#27ae60" : f > 0.12 ? "#f2c94c" : "#eb5757", rx: 1 }, g);
      tip = `${v.id} (${v.kind}) heading ${Math.round(v.heading)}°, fuel ${v.fuel.toFixed(1)} of ${v.fuel_capacity}`;
    }
    if (v.accepted != null) {
      // What its node let in and kept out (telemetry): a vehicle refusing an operator's
      // unsigned messages, or a forger's, shows here.
      const net = svgEl("text", { x: 12, y: 25, class: v.refused ? "vehicle-net refused" : "vehicle-net", "data-accepted": v.accepted, "data-refused": v.refused || 0 }, g);
      net.textContent = v.refused ? `rx ${v.accepted} · refused ${v.refused} (${v.refusal})` : `rx ${v.accepted}`;
      tip = `${tip || v.id}; datagrams accepted ${v.accepted}, refused ${v.refused || 0}${v.refusal ? ", mostly " + v.refusal : ""}`;
    }
    if (tip) svgEl("title", {}, g).textContent = tip;
  }
}

// ------------------------------------------------------------------ side panels

function renderTasks(world) {
  const box = $("#tasks");
  $("#task-count").textContent = world.tasks.length ? `(${world.tasks.length})` : "";
  if (!world.tasks.length) { box.innerHTML = '<div class="muted empty">No tasks yet. Click the map to place a target.</div>'; return; }
  const tasks = [...world.tasks].reverse();
  box.innerHTML = tasks.map((g) => {
    const sel = ui.selected && ui.selected.startsWith(g.group + "/");
    const parts = g.tasks.map((p) => `
      <div class="part${ui.selected === p.id ? " selected" : ""}" data-task="${esc(p.id)}" data-state="${p.state}">
        <span class="role" style="color:${ROLE_COLORS[p.index % ROLE_COLORS.length]}">${esc(p.name)}</span>
        <span class="chip ${p.state}">${p.state}</span>
        <span class="who">${p.assignee ? esc(p.assignee) + " · " + fmtT(p.time) + " · " + fmtH(p.heading) : p.failed ? esc(p.failed) : "unassigned"}${p.challenged != null && p.state !== "done" ? ' <span title="challenged">⚠</span>' : ""}</span>
      </div>`).join("");
    const canAct = g.state !== "retracted" && g.state !== "done";
    return `<div class="task-card${sel ? " selected" : ""}" data-group="${esc(g.group)}" data-state="${g.state}">
      <div class="head"><span class="name">${esc(g.template)}</span><span class="gid" title="${esc(g.group)}">${esc(g.group)}</span><span class="chip ${g.state}">${g.state}</span></div>
      <div class="meta">at (${g.x.toFixed(0)}, ${g.y.toFixed(0)}) · lead ${esc(g.lead || "—")} · epoch ${g.epoch}${g.version ? " · v" + g.version : ""} · by ${esc(g.issuer)}</div>
      ${parts}
      ${canAct ? `<div class="actions"><button class="small modify-btn" data-group="${esc(g.group)}">Modify</button><button class="small danger retract-btn" data-group="${esc(g.group)}">Retract</button></div>` : ""}
    </div>`;
  }).join("");
}

function renderAlerts() {
  const box = $("#alerts");
  if (!ui.alerts.length) return;
  const now = ui.world ? ui.world.now : 0;
  box.innerHTML = ui.alerts.slice(-40).reverse().map((a) => `
    <div class="alert ${a.kind}${now - a.t < 3 ? " fresh" : ""}" data-kind="${a.kind}" data-group="${esc(a.group)}" data-index="${a.index}">
      <span class="when">${fmtClock(a.t).slice(2)}</span><span class="kind">${a.kind}</span>${esc(a.detail)}
    </div>`).join("");
  const serious = ui.alerts.filter((a) => a.kind !== "claim").length;
  const badge = $("#alert-badge");
  badge.classList.toggle("hidden", !serious);
  badge.textContent = `${serious} alert${serious === 1 ? "" : "s"}`;
}

function renderTemplates() {
  const sel = $("#template-select");
  const comp = ui.templates.filter((t) => t.composite), kinds = ui.templates.filter((t) => !t.composite);
  const opt = (t) => `<option value="${esc(t.name)}">${esc(t.name)}${t.composite ? ` (${t.roles.length} roles)` : ""}</option>`;
  sel.innerHTML = `<optgroup label="templates">${comp.map(opt).join("")}</optgroup><optgroup label="single tasks">${kinds.map(opt).join("")}</optgroup>`;
  if (ui.templates.some((t) => t.name === "three-phase")) sel.value = "three-phase";
  describeTemplate();
}
function describeTemplate() {
  const t = ui.templates.find((x) => x.name === $("#template-select").value);
  $("#template-desc").textContent = t ? `${t.description}${t.composite ? " — roles: " + t.roles.map((r) => r.name).join(", ") : ""}` : "";
}

function renderInject() {
  const panel = $("#inject-panel");
  panel.classList.toggle("modifying", !!ui.modifying);
  $("#inject-title").textContent = ui.modifying ? `Modify ${shortGroup(ui.modifying)}` : "New task";
  $("#inject-btn").textContent = ui.modifying ? "Apply change" : "Inject";
  $("#cancel-btn").classList.toggle("hidden", !ui.modifying && !ui.target);
  $("#inject-btn").disabled = !ui.target && !ui.modifying;
  $("#target-readout").textContent = ui.target
    ? `target (${ui.target.x.toFixed(0)} m, ${ui.target.y.toFixed(0)} m)`
    : ui.modifying ? "click the map to move the target, or change the template" : "no target yet: click on the map";
  $("#map-hint").textContent = ui.modifying ? "Click the map to move the target" : ui.target ? "Choose a template and press Inject" : "Click the map to place a target";
}

// ------------------------------------------------------------------ timeline

function renderTypeFilters() {
  $("#filter-types").innerHTML = ui.messageTypes.map((t) =>
    `<span class="type-toggle${ui.typesOn.has(t) ? " on" : ""}" data-type="${t}">${t}</span>`).join("");
}
function renderTaskFilter(world) {
  const sel = $("#filter-task");
  const cur = sel.value;
  const opts = ['<option value="">all tasks</option>'];
  for (const g of world.tasks) {
    opts.push(`<option value="${esc(g.group)}">${esc(g.template)} ${esc(shortGroup(g.group))}</option>`);
    for (const p of g.tasks) opts.push(`<option value="${esc(p.id)}">  · ${esc(p.name)}</option>`);
  }
  const html = opts.join("");
  if (sel.dataset.html !== html) { sel.innerHTML = html; sel.dataset.html = html; sel.value = cur; }
}
function rowVisible(r) {
  if (!ui.typesOn.has(r.type)) return false;
  const f = $("#filter-task").value;
  if (!f) return true;
  const [g, i] = f.split("/");
  if (r.group !== g) return false;
  return i === undefined || !r.indices.length || r.indices.includes(Number(i));
}
function renderTimeline(full) {
  const body = $("#timeline tbody");
  const rows = ui.timeline.filter(rowVisible).slice(-400);
  const html = rows.map((r) => `<tr class="msg${r.type === "Challenge" ? " hot" : ""}" data-type="${r.type}" data-group="${esc(r.group)}">
    <td class="t">${r.t.toFixed(2)}</td><td><span class="mtype ${r.type}">${r.type}</span></td>
    <td class="who">${esc(r.from)} → ${esc(r.to)}</td><td class="summary">${esc(r.summary)}</td></tr>`).join("");
  if (full || body.dataset.count !== String(rows.length) || body.dataset.last !== String(rows.length ? rows[rows.length - 1].seq : 0)) {
    body.innerHTML = html;
    body.dataset.count = String(rows.length);
    body.dataset.last = String(rows.length ? rows[rows.length - 1].seq : 0);
    if ($("#follow").checked) { const box = $("#timeline"); box.scrollTop = box.scrollHeight; }
  }
}

// ------------------------------------------------------------------ cost heatmaps

const VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
function colour(u) {
  u = Math.max(0, Math.min(1, u)) * (VIRIDIS.length - 1);
  const i = Math.min(Math.floor(u), VIRIDIS.length - 2), f = u - i;
  const c = VIRIDIS[i].map((a, j) => Math.round(a + f * (VIRIDIS[i + 1][j] - a)));
  return `rgb(${c.join(",")})`;
}

function selectTask(id) {
  ui.selected = id;
  ui.costsKey = "";
  const [g] = id.split("/");
  $("#filter-task").value = g;
  renderTimeline(true);
  if (ui.world) { renderTasks(ui.world); drawMap(ui.world); }
  loadCosts();
}

async function loadCosts() {
  const id = ui.selected;
  if (!id) return;
  const bidders = (ui.world && ui.world.costs[id]) || [];
  const part = findPart(id);
  const key = `${id}|${bidders.join(",")}|${part ? part.assignee + part.time + part.heading : ""}`;
  if (key === ui.costsKey) return;
  ui.costsKey = key;
  const r = await fetch(`/api/costs?task=${encodeURIComponent(id)}`);
  ui.costs = r.ok ? await r.json() : null;
  renderCosts();
}
function findPart(id) {
  if (!ui.world) return null;
  for (const g of ui.world.tasks) for (const p of g.tasks) if (p.id === id) return p;
  return null;
}

function renderCosts() {
  const box = $("#costs");
  const part = findPart(ui.selected);
  $("#costs-title").textContent = part ? `— ${part.name} (${ui.selected})` : "";
  const c = ui.costs;
  if (!c || !Object.keys(c.bidders).length) {
    box.innerHTML = `<div class="muted empty">${ui.selected ? "No bids heard for this task yet." : "Select a task to see each bidder's cost over time and heading."}</div>`;
    return;
  }
  // Put time on x and the other axis (heading) on y, whatever the order on the wire.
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
  const left = 34, top = 4, bottom = 18;
  const W = left + ax.count * cell.w + 4, H = top + ay.count * cell.h + bottom;
  box.innerHTML = "";
  const names = Object.keys(c.bidders).sort((a, b) => (award && a === award.vehicle ? -1 : award && b === award.vehicle ? 1 : a.localeCompare(b)));
  for (const bidder of names) {
    const grid = c.bidders[bidder];
    const val = (xi, yi) => (ti === 0 ? grid[xi][yi] : grid[yi][xi]);
    const win = award && award.vehicle === bidder;
    let best = Infinity;
    for (const row of grid) for (const v of row) if (v != null) best = Math.min(best, v);
    const div = document.createElement("div");
    div.className = `heatmap${win ? " winner" : ""}`;
    div.dataset.bidder = bidder;
    const at = chosen && chosen.xi != null && chosen.xi >= 0 && chosen.xi < ax.count ? val(chosen.xi, chosen.yi) : null;
    div.innerHTML = `<div class="hm-title"><span><b>${esc(bidder)}</b>${win ? " — winner" : ""}</span><span class="muted">min ${isFinite(best) ? best.toFixed(1) : "—"}${at != null && win ? ` · chosen ${at.toFixed(1)}` : ""}</span></div>`;
    const svg = svgEl("svg", { width: W, height: H, viewBox: `0 0 ${W} ${H}` });
    for (let xi = 0; xi < ax.count; xi++) {
      for (let yi = 0; yi < ay.count; yi++) {
        const v = val(xi, yi);
        const r = svgEl("rect", { x: left + xi * cell.w, y: top + (ay.count - 1 - yi) * cell.h, width: cell.w - 1, height: cell.h - 1,
          fill: v == null ? "#262c34" : colour(hi > lo ? (v - lo) / (hi - lo) : 0.5) }, svg);
        const tip = svgEl("title", {}, r);
        tip.textContent = `${ax.name} ${(ax.start + xi * ax.step).toFixed(1)}${ay.name ? `, ${ay.name} ${(ay.start + yi * ay.step).toFixed(0)}` : ""}: ${v == null ? "infeasible" : v.toFixed(2)}`;
      }
    }
    for (let yi = 0; yi < ay.count; yi += ay.count > 8 ? 2 : 1) {
      svgEl("text", { x: left - 3, y: top + (ay.count - 1 - yi) * cell.h + cell.h - 3, "text-anchor": "end" }, svg).textContent = ay.name ? `${Math.round(ay.start + yi * ay.step)}°` : "";
    }
    const every = Math.max(1, Math.ceil(ax.count / 6));
    for (let xi = 0; xi < ax.count; xi += every) {
      svgEl("text", { x: left + xi * cell.w, y: H - 5 }, svg).textContent = `${Math.round(ax.start + xi * ax.step)}s`;
    }
    if (chosen && chosen.xi != null && chosen.xi >= 0 && chosen.xi < ax.count) {
      svgEl("rect", { class: win ? "chosen" : "chosen-other", x: left + chosen.xi * cell.w - 1.5, y: top + (ay.count - 1 - chosen.yi) * cell.h - 1.5,
        width: cell.w + 2, height: cell.h + 2, fill: "none", stroke: win ? "#ff4d4d" : "#ffffff", "stroke-width": win ? 2.5 : 1, "stroke-dasharray": win ? "" : "2 2" }, svg);
    }
    div.appendChild(svg);
    box.appendChild(div);
  }
  const scale = document.createElement("div");
  scale.className = "scale";
  scale.innerHTML = `<span>cost ${lo.toFixed(1)}</span><span class="bar" style="background:linear-gradient(90deg,${[0, .25, .5, .75, 1].map(colour).join(",")})"></span><span>${hi.toFixed(1)}</span><span class="bar" style="width:12px;background:#262c34"></span><span>infeasible</span>${award ? `<span>· chosen: ${esc(award.vehicle)} ${award.values.time != null ? "t=" + award.values.time.toFixed(1) + " s" : ""} ${award.values.heading != null ? award.values.heading.toFixed(0) + "°" : ""}</span>` : ""}`;
  box.appendChild(scale);
}

// ------------------------------------------------------------------ frames

function onFrame(world) {
  ui.world = world;
  for (const r of world.timeline) ui.timeline.push(r);
  if (ui.timeline.length > 3000) ui.timeline.splice(0, ui.timeline.length - 3000);
  const fresh = world.alerts.length > 0;
  for (const a of world.alerts) ui.alerts.push(a);
  $("#clock").textContent = fmtClock(world.now);
  $("#title").textContent = `${world.clock.title || ""} · operator node ${world.clock.node || ""}`;
  $("#pause-btn").textContent = world.clock.paused ? "Resume" : "Pause";
  $("#pause-btn").classList.toggle("primary", !!world.clock.paused);
  $("#controls").classList.toggle("hidden", !world.clock.controllable);
  const sp = $("#speed-select");
  if (document.activeElement !== sp) sp.value = String(world.clock.speed);
  drawMap(world);
  renderTasks(world);
  renderTaskFilter(world);
  if (world.timeline.length) renderTimeline(false);
  if (fresh) {
    renderAlerts();
    const b = $("#alert-badge");
    if (world.alerts.some((a) => a.kind === "challenge" || a.kind === "reoffer")) { b.classList.remove("hot"); void b.offsetWidth; b.classList.add("hot"); }
  }
  if (ui.selected) loadCosts();
  document.body.dataset.now = String(world.now);
}

function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  ws.onopen = () => { const c = $("#conn"); c.textContent = "live"; c.className = "conn up"; };
  ws.onclose = () => { const c = $("#conn"); c.textContent = "offline"; c.className = "conn down"; setTimeout(connect, 1000); };
  ws.onmessage = (ev) => { const m = JSON.parse(ev.data); if (m.type === "world") onFrame(m); };
}

// ------------------------------------------------------------------ wiring

function showError(msg) { const e = $("#inject-error"); e.textContent = msg; e.classList.toggle("hidden", !msg); }

async function submit() {
  showError("");
  const template = $("#template-select").value;
  try {
    if (ui.modifying) {
      const body = { group: ui.modifying, template };
      if (ui.target) { body.x = ui.target.x; body.y = ui.target.y; }
      await post("/api/modify", body);
    } else {
      const r = await post("/api/inject", { template, x: ui.target.x, y: ui.target.y });
      ui.selected = `${r.group}/0`;
      ui.costsKey = "";
    }
    ui.target = null; ui.modifying = null;
    renderInject();
  } catch (err) { showError(err.message); }
}

function init() {
  $("#map").addEventListener("click", (ev) => {
    if (!ui.view) return;
    const svg = $("#map");
    const pt = svg.createSVGPoint(); pt.x = ev.clientX; pt.y = ev.clientY;
    const p = pt.matrixTransform(svg.getScreenCTM().inverse());
    const [x, y] = toWorld(p.x, p.y);
    ui.target = { x: Math.round(x), y: Math.round(y) };
    renderInject();
    if (ui.world) drawMap(ui.world);
  });
  $("#template-select").addEventListener("change", describeTemplate);
  $("#inject-btn").addEventListener("click", submit);
  $("#cancel-btn").addEventListener("click", () => { ui.target = null; ui.modifying = null; showError(""); renderInject(); if (ui.world) drawMap(ui.world); });
  $("#tasks").addEventListener("click", async (ev) => {
    const retract = ev.target.closest(".retract-btn"), modify = ev.target.closest(".modify-btn"), part = ev.target.closest(".part");
    if (retract) {
      try { await post("/api/retract", { group: retract.dataset.group }); } catch (err) { showError(err.message); }
    } else if (modify) {
      ui.modifying = modify.dataset.group; ui.target = null;
      const g = ui.world.tasks.find((t) => t.group === ui.modifying);
      if (g) $("#template-select").value = g.template;
      describeTemplate(); renderInject();
    } else if (part) selectTask(part.dataset.task);
  });
  $("#alerts").addEventListener("click", (ev) => {
    const a = ev.target.closest(".alert");
    if (a) selectTask(`${a.dataset.group}/${Math.max(0, Number(a.dataset.index))}`);
  });
  $("#pause-btn").addEventListener("click", () => post("/api/control", { paused: !(ui.world && ui.world.clock.paused) }).catch(showError));
  $("#speed-select").addEventListener("change", (ev) => post("/api/control", { speed: Number(ev.target.value) }).catch(showError));
  $("#filter-task").addEventListener("change", () => renderTimeline(true));
  $("#filter-types").addEventListener("click", (ev) => {
    const t = ev.target.closest(".type-toggle");
    if (!t) return;
    if (ui.typesOn.has(t.dataset.type)) ui.typesOn.delete(t.dataset.type); else ui.typesOn.add(t.dataset.type);
    renderTypeFilters(); renderTimeline(true);
  });
  document.addEventListener("keydown", (ev) => {
    if (ev.key === "Escape") $("#cancel-btn").click();
    if (ev.key === " " && ev.target === document.body) { ev.preventDefault(); $("#pause-btn").click(); }
  });
  window.addEventListener("resize", () => { ui.view = null; if (ui.world) drawMap(ui.world); });
  $("#legend").innerHTML = STATES.map((s) => `<span><i style="background:var(--${s})"></i>${s}</span>`).join("") +
    '<span><i style="background:#56ccf2"></i>vehicle on a task</span><span style="color:#eb5757">✕ lost</span>';
  fetch("/api/templates").then((r) => r.json()).then((d) => {
    ui.templates = d.templates;
    ui.messageTypes = d.message_types;
    ui.typesOn = new Set(ui.messageTypes.filter((t) => t !== "BidAck"));
    renderTemplates(); renderTypeFilters(); renderInject();
    connect();
  });
}

init();
