// collabtask console: the map.  Leaflet (vendored) in WGS84: the server sends lat/lon and
// true bearings.  Every layer is keyed (mission, part, vehicle) and updated in place, so a
// click, a hover or keyboard focus on a marker survives the frames that arrive 4 times a second.
"use strict";

const ROLE_COLORS = ["#56ccf2", "#f2994a", "#6fcf97", "#d08ef0", "#f2c94c", "#ff8a80", "#a78bfa", "#2dd4bf"];
const CORRIDOR_PX = 90;      // corridors are drawn this many pixels long at every zoom
const FINISHED_FADE = 20;    // mission seconds a finished mission stays on the map

const CMap = {
  map: null,
  cfg: null,
  handlers: null,
  targets: new Map(),    // group -> {marker, state, label}
  corridors: new Map(),  // part id -> {line, bearing, latlng}
  vehicles: new Map(),   // vehicle id -> {marker, trail}
  pending: null,
  placing: false,
  fitted: false,
  showFinished: false,
  selectedGroup: "",
};

// An offline base: a latitude/longitude graticule drawn on canvas tiles, no network at all.
const OfflineGrid = L.GridLayer.extend({
  createTile(coords) {
    const tile = document.createElement("canvas");
    const size = this.getTileSize();
    tile.width = size.x; tile.height = size.y;
    const ctx = tile.getContext("2d");
    ctx.fillStyle = "#1a2130"; ctx.fillRect(0, 0, size.x, size.y);
    const map = this._map;
    const nw = map.unproject([coords.x * size.x, coords.y * size.y], coords.z);
    const se = map.unproject([(coords.x + 1) * size.x, (coords.y + 1) * size.y], coords.z);
    const dlon = se.lng - nw.lng;
    const steps = [10, 5, 2, 1, 0.5, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001, 0.0005, 0.0002, 0.0001, 0.00005];
    const step = steps.find((s) => s <= dlon / 1.5) || steps[steps.length - 1];
    const digits = Math.max(0, Math.ceil(-Math.log10(step)));
    ctx.strokeStyle = "#33405a"; ctx.lineWidth = 1;
    ctx.fillStyle = "#c9d3df"; ctx.font = "10px ui-monospace, monospace";
    // Labels on every third row and column of tiles only: a graticule, not a wall of numbers.
    const labelLon = ((coords.y % 3) + 3) % 3 === 0, labelLat = ((coords.x % 3) + 3) % 3 === 0;
    for (let lon = Math.ceil(nw.lng / step) * step; lon <= se.lng; lon += step) {
      const x = Math.round(((lon - nw.lng) / dlon) * size.x) + 0.5;
      ctx.beginPath(); ctx.moveTo(x, 0); ctx.lineTo(x, size.y); ctx.stroke();
      if (labelLon) ctx.fillText(`${Math.abs(lon).toFixed(digits)}°${lon < 0 ? "W" : "E"}`, x + 3, 12);
    }
    const top = map.project(nw, coords.z).y;
    for (let lat = Math.ceil(se.lat / step) * step; lat <= nw.lat; lat += step) {
      const y = Math.round(map.project([lat, nw.lng], coords.z).y - top) + 0.5;
      ctx.beginPath(); ctx.moveTo(0, y); ctx.lineTo(size.x, y); ctx.stroke();
      if (labelLat) ctx.fillText(`${Math.abs(lat).toFixed(digits)}°${lat < 0 ? "S" : "N"}`, 3, y - 3);
    }
    return tile;
  },
});

const NorthArrow = L.Control.extend({
  options: { position: "topright" },
  onAdd() {
    const d = L.DomUtil.create("div", "north-arrow");
    d.setAttribute("role", "img");
    d.setAttribute("aria-label", "north is up");
    d.innerHTML = '<svg viewBox="0 0 20 28" width="20" height="28" aria-hidden="true"><path d="M10 2L16 18H4Z" fill="#e6edf3"/><text x="10" y="27" text-anchor="middle">N</text></svg>';
    return d;
  },
});

function initMap(cfg, handlers) {
  CMap.cfg = cfg; CMap.handlers = handlers;
  const map = L.map("map", { keyboard: true, minZoom: 3, maxZoom: 19, zoomSnap: 0.25, wheelPxPerZoomLevel: 90 });
  CMap.map = map;
  map.attributionControl.setPrefix("Leaflet");
  if (cfg.tiles) {
    L.tileLayer(cfg.tiles.url, { attribution: cfg.tiles.attribution || "", maxZoom: 19, crossOrigin: true }).addTo(map);
  } else {
    new OfflineGrid({ attribution: "offline grid" }).addTo(map);
  }
  L.control.scale({ imperial: false, maxWidth: 160 }).addTo(map);
  new NorthArrow().addTo(map);
  if (cfg.area && cfg.area.length >= 3) {
    L.polygon(cfg.area, { color: "#f2c94c", weight: 1.5, dashArray: "6 6", fill: false, interactive: false }).addTo(map);
  }
  for (const o of cfg.overlays || []) {
    L.geoJSON(o.geojson, { interactive: false, style: { color: "#ff8a65", weight: 2, fillOpacity: 0.12 } }).addTo(map);
  }
  map.setView([cfg.origin.lat, cfg.origin.lon], 13);
  map.getContainer().setAttribute("aria-label", "mission map: arrow keys pan, + and - zoom, Enter places a target in placement mode");
  map.on("click", (e) => { if (CMap.placing) handlers.place(e.latlng); });
  map.getContainer().addEventListener("keydown", (e) => {
    if (e.target === map.getContainer() && CMap.placing && e.key === "Enter") { e.preventDefault(); handlers.place(map.getCenter()); }
  });
  map.on("zoomend", () => { for (const c of CMap.corridors.values()) placeCorridor(c); scheduleDeclutter(); });
  map.on("moveend", scheduleDeclutter);
}

function setPlacing(on) {
  CMap.placing = on;
  CMap.map.getContainer().classList.toggle("placing", on);
}

function sameLL(a, b) { return a && b && a.lat === b[0] && a.lng === b[1]; }

function insideArea(lat, lon) {
  const ring = CMap.cfg.area || [];
  if (ring.length < 3) return true;
  let inside = false;
  for (let i = 0, j = ring.length - 1; i < ring.length; j = i++) {
    const [yi, xi] = ring[i], [yj, xj] = ring[j];
    if ((yi > lat) !== (yj > lat) && lon < ((xj - xi) * (lat - yi)) / (yj - yi) + xi) inside = !inside;
  }
  return inside;
}

// ------------------------------------------------------------------ targets and corridors

function placeCorridor(c) {
  const map = CMap.map;
  const p = map.latLngToLayerPoint(c.latlng);
  const b = (c.bearing * Math.PI) / 180;
  const start = map.layerPointToLatLng(L.point(p.x - CORRIDOR_PX * Math.sin(b), p.y + CORRIDOR_PX * Math.cos(b)));
  c.line.setLatLngs([start, c.latlng]);
}

function visibleGroup(g, now) {
  if (CMap.showFinished || g.finished_at == null) return true;
  return now - g.finished_at < FINISHED_FADE;
}

function updateTargets(world) {
  const map = CMap.map, seen = new Set(), seenParts = new Set();
  for (const g of world.tasks) {
    seen.add(g.group);
    let t = CMap.targets.get(g.group);
    if (!t) {
      const icon = L.divIcon({ className: "target", html: '<span class="ring"></span><span class="dot"></span>', iconSize: [26, 26] });
      const marker = L.marker([g.lat, g.lon], { icon, keyboard: true, riseOnHover: true });
      marker.on("click", () => CMap.handlers.select(`${g.group}/0`));
      marker.bindTooltip("", { permanent: true, direction: "right", offset: [12, 0], className: "map-label target-label" });
      t = { marker, label: "", state: "", shown: false };
      CMap.targets.set(g.group, t);
    }
    const show = visibleGroup(g, world.now);
    if (show && !t.shown) {
      t.marker.addTo(map);
      t.state = ""; t.label = "";  // a re-added marker has a new element
      const el = t.marker.getElement();
      el.dataset.group = g.group;
      el.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); CMap.handlers.select(`${g.group}/0`); } });
      t.shown = true;
    } else if (!show && t.shown) { t.marker.remove(); t.shown = false; }
    if (!sameLL(t.marker.getLatLng(), [g.lat, g.lon])) t.marker.setLatLng([g.lat, g.lon]);
    const el = t.marker.getElement();
    if (el && t.state !== g.state) { el.dataset.state = g.state; t.state = g.state; }
    const label = `${g.mission} — ${g.state}`;
    if (el && label !== t.label) { t.marker.setTooltipContent(label); el.setAttribute("aria-label", `${label}: select`); t.label = label; }
    if (el) el.classList.toggle("selected", CMap.selectedGroup === g.group);
    for (const p of g.tasks) {
      seenParts.add(p.id);
      let c = CMap.corridors.get(p.id);
      const want = show && p.bearing != null && g.state !== "retracted" && p.state !== "failed";
      if (!want) { if (c) { c.line.remove(); CMap.corridors.delete(p.id); } continue; }
      const color = ROLE_COLORS[p.index % ROLE_COLORS.length];
      if (!c) {
        const line = L.polyline([], { color, weight: 4, opacity: 0.9, className: "corridor" }).addTo(map);
        line.on("click", () => CMap.handlers.select(p.id));
        line.bindTooltip("", { direction: "left", className: "map-label corridor-label", sticky: false });
        c = { line, bearing: null, latlng: null, label: "", permanent: null };
        CMap.corridors.set(p.id, c);
        const el = line.getElement();
        if (el) {
          el.dataset.task = p.id;
          el.setAttribute("tabindex", "0");
          el.setAttribute("role", "button");
          el.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); CMap.handlers.select(p.id); } });
        }
      }
      const el = c.line.getElement();
      if (el) { el.dataset.state = p.state; el.setAttribute("stroke-dasharray", p.state === "done" ? "" : "8 5"); }
      if (c.bearing !== p.bearing || !sameLL(c.latlng, [p.lat, p.lon])) {
        c.bearing = p.bearing; c.latlng = L.latLng(p.lat, p.lon); placeCorridor(c);
      }
      const label = `${p.name} · ${p.assignee || "?"} · ${fmtClock(p.time)} · ${fmtBearing(p.bearing)}`;
      if (label !== c.label) { c.line.setTooltipContent(label); c.label = label; if (el) el.setAttribute("aria-label", `corridor ${label}`); }
      const permanent = CMap.selectedGroup === g.group;
      if (permanent !== c.permanent) {
        c.line.unbindTooltip();
        c.line.bindTooltip(label, { direction: "left", className: "map-label corridor-label", permanent });
        c.permanent = permanent;
      }
    }
  }
  for (const [gid, t] of CMap.targets) if (!seen.has(gid)) { t.marker.remove(); CMap.targets.delete(gid); }
  for (const [pid, c] of CMap.corridors) if (!seenParts.has(pid)) { c.line.remove(); CMap.corridors.delete(pid); }
}

// ------------------------------------------------------------------ vehicles

const SHAPES = {
  arrow: "M0 -11L7 8L0 4L-7 8Z",
  rotor: "M-7 -7L7 7M-7 7L7 -7M0 -4a4 4 0 1 0 0.01 0",
  ground: "M-6 -8H6V8H-6Z",
  lost: "M-7 -7L7 7M-7 7L7 -7",
};

function updateVehicles(world) {
  const map = CMap.map, seen = new Set();
  for (const v of world.vehicles) {
    seen.add(v.id);
    let e = CMap.vehicles.get(v.id);
    if (!e) {
      const icon = L.divIcon({
        className: "vehicle", iconSize: [24, 24],
        html: '<svg class="veh-shape" viewBox="-12 -12 24 24" width="24" height="24" aria-hidden="true"><path/></svg>' +
          '<div class="veh-label"><b class="veh-id"></b> <span class="veh-sub"></span><div class="veh-fuel"><i></i></div><div class="vehicle-net"></div></div>',
      });
      const marker = L.marker([v.lat, v.lon], { icon, interactive: false, keyboard: false, zIndexOffset: 500 }).addTo(map);
      const trail = L.polyline([], { className: "trail", weight: 2, interactive: false }).addTo(map);
      e = { marker, trail, key: "", trailKey: "" };
      CMap.vehicles.set(v.id, e);
      const el = marker.getElement();
      el.dataset.id = v.id;
      el.querySelector(".veh-id").textContent = v.id;
    }
    if (!sameLL(e.marker.getLatLng(), [v.lat, v.lon])) e.marker.setLatLng([v.lat, v.lon]);
    const el = e.marker.getElement();
    const shape = !v.alive ? "lost" : v.kind === "rotorcraft" ? "rotor" : v.kind === "ground" ? "ground" : "arrow";
    const sub = v.alive ? `${v.kind} ${fmtBearing(v.bearing)}${v.task ? " → " + roleName(v.task) : ""}` : "LOST";
    const fuel = v.fuel != null && v.fuel_capacity ? Math.max(0, Math.min(1, v.fuel / v.fuel_capacity)) : null;
    const key = [v.alive, shape, Math.round(v.bearing), sub, fuel == null ? "" : fuel.toFixed(2), v.accepted, v.refused, v.task ? 1 : 0].join("|");
    if (key !== e.key) {
      e.key = key;
      el.dataset.alive = String(v.alive);
      const svg = el.querySelector(".veh-shape");
      svg.style.transform = shape === "lost" ? "" : `rotate(${v.bearing}deg)`;
      const path = svg.querySelector("path");
      path.setAttribute("d", SHAPES[shape]);
      path.setAttribute("class", v.alive ? (v.task ? "busy" : "idle") : "lost");
      el.querySelector(".veh-sub").textContent = sub;
      const bar = el.querySelector(".veh-fuel");
      bar.classList.toggle("hidden", fuel == null);
      if (fuel != null) {
        const i = bar.querySelector("i");
        i.style.width = `${(fuel * 100).toFixed(0)}%`;
        i.className = fuel > 0.3 ? "ok" : fuel > 0.12 ? "low" : "empty";
        bar.title = `fuel ${v.fuel.toFixed(1)} of ${v.fuel_capacity}`;
      }
      const net = el.querySelector(".vehicle-net");
      net.classList.toggle("hidden", v.accepted == null);
      if (v.accepted != null) {
        net.dataset.accepted = String(v.accepted);
        net.dataset.refused = String(v.refused || 0);
        net.classList.toggle("refused", !!v.refused);
        net.textContent = v.refused ? `rx ${v.accepted} · refused ${v.refused} (${v.refusal})` : `rx ${v.accepted}`;
      }
    }
    const last = v.track.length ? v.track[v.track.length - 1] : null;
    const trailKey = `${v.track.length}|${last}|${v.lat},${v.lon}`;
    if (trailKey !== e.trailKey) {
      e.trailKey = trailKey;
      e.trail.setLatLngs([...v.track, [v.lat, v.lon]]);
      const tel = e.trail.getElement();
      if (tel) tel.classList.toggle("dead", !v.alive);
    }
  }
  for (const [vid, e] of CMap.vehicles) if (!seen.has(vid)) { e.marker.remove(); e.trail.remove(); CMap.vehicles.delete(vid); }
}

function showPending(target, modifying) {
  if (!target) { if (CMap.pending) { CMap.pending.remove(); CMap.pending = null; } return; }
  if (!CMap.pending) {
    const icon = L.divIcon({ className: "pending-target", iconSize: [40, 40],
      html: '<svg viewBox="-20 -20 40 40" width="40" height="40" aria-hidden="true"><circle r="13"/><path d="M-20 0H-8M8 0H20M0 -20V-8M0 8V20"/></svg><span class="pending-label"></span>' });
    CMap.pending = L.marker([target.lat, target.lon], { icon, interactive: false, keyboard: false, zIndexOffset: 1000 }).addTo(CMap.map);
    CMap.pending.getElement().id = "pending-target";
  }
  CMap.pending.setLatLng([target.lat, target.lon]);
  CMap.pending.getElement().querySelector(".pending-label").textContent = modifying ? "move here?" : "new target";
}

function fitActive(world) {
  const pts = [];
  for (const g of world.tasks) if (g.finished_at == null) pts.push([g.lat, g.lon]);
  for (const v of world.vehicles) if (v.alive) pts.push([v.lat, v.lon]);
  if (!pts.length) return false;
  const b = L.latLngBounds(pts);
  CMap.map.fitBounds(b.pad(0.25), { maxZoom: 15, animate: false });
  return true;
}

function drawMap(world) {
  CMap.showFinished = document.getElementById("show-finished").checked;
  updateTargets(world);
  updateVehicles(world);
  if (!CMap.fitted) CMap.fitted = fitActive(world);
  scheduleDeclutter();
}

// Labels that overlap one drawn before them are hidden (selected mission first, then active
// missions, then vehicles), so names and times stay readable at every zoom.
let declutterTimer = 0;
function scheduleDeclutter() {
  if (declutterTimer) return;
  declutterTimer = setTimeout(() => { declutterTimer = 0; declutter(); }, 300);
}
function declutter() {
  const labels = [...document.querySelectorAll("#map .map-label, #map .veh-label")];
  const rank = (el) => (el.classList.contains("corridor-label") ? 0 : el.classList.contains("target-label") ? 1 : 2);
  labels.sort((a, b) => rank(a) - rank(b));
  const kept = [];
  for (const el of labels) {
    el.classList.remove("declutter-hidden");
    const r = el.getBoundingClientRect();
    if (!r.width) continue;
    const hit = kept.some((k) => r.left < k.right && r.right > k.left && r.top < k.bottom && r.bottom > k.top);
    if (hit) el.classList.add("declutter-hidden"); else kept.push(r);
  }
}
