// The dashboard page: state from /api/events (server-sent events), else /api/state polled.
"use strict";

const UNKNOWN = "unknown";
const performers = new Map();  // id -> its section element

function hue(label) {
  let h = 0;
  for (const c of label) h = (h * 31 + c.charCodeAt(0)) % 360;
  return h;
}

function colour(label) {
  // Units that share a label ("wave", "wave#2") share its colour.
  return label === UNKNOWN ? "#b0b4bc" : `hsl(${hue(label.split("#")[0])}, 65%, 50%)`;
}

function section(id) {
  let node = performers.get(id);
  if (!node) {
    node = document.getElementById("performer-template").content.firstElementChild.cloneNode(true);
    node.dataset.performer = id;
    node.querySelector(".name").textContent = id;
    document.getElementById("performers").appendChild(node);
    performers.set(id, node);
  }
  return node;
}

function drawTimeline(canvas, timeline, seconds) {
  const ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height;
  ctx.clearRect(0, 0, w, h);
  for (const span of timeline) {
    const x0 = w * (1 + span.from_s / seconds), x1 = w * (1 + span.to_s / seconds);
    ctx.fillStyle = colour(span.label);
    ctx.fillRect(x0, 0, Math.max(1, x1 - x0), h);
    if (span.label === UNKNOWN) {  // hatched: visibly not an action
      ctx.strokeStyle = "#6b7080";
      ctx.beginPath();
      for (let x = x0 - h; x < x1; x += 6) { ctx.moveTo(Math.max(x, x0), h); ctx.lineTo(Math.min(x + h, x1), 0); }
      ctx.stroke();
    }
  }
}

function drawFigure(ctx, pose, bones, centre, scale, style) {
  if (!pose) return;
  ctx.strokeStyle = style;
  ctx.lineWidth = 3;
  ctx.beginPath();
  for (const [a, b] of bones) {
    const p = pose[a], q = pose[b];
    if (!p || !q) continue;
    // Front view: the body faces the viewer, so its left (+y) is on the viewer's right.
    ctx.moveTo(centre - p[0] * scale, 205 - p[1] * scale);
    ctx.lineTo(centre - q[0] * scale, 205 - q[1] * scale);
  }
  ctx.stroke();
}

function render(state) {
  const service = document.getElementById("service");
  const s = state.service;
  service.classList.toggle("down", !s.reachable);
  service.textContent = s.reachable
    ? `${s.instance}: ${s.frames_per_s ?? "-"} frames/s, ${s.n_performers} performers, up ${s.uptime_s} s`
    : `service unreachable: ${s.problem || "no status yet"}`;
  const problems = [];
  if (!s.reachable) problems.push(`The service is not answering (${s.problem || "no status yet"}); showing what was last heard.`);
  for (const [kind, n] of Object.entries(state.malformed)) problems.push(`${n} malformed message(s) on the ${kind} key ignored.`);
  const box = document.getElementById("problems");
  box.hidden = problems.length === 0;
  box.textContent = problems.join(" ");

  const robot = state.robots[0];
  const seen = new Set();
  for (const p of state.performers) {
    seen.add(p.performer);
    const node = section(p.performer);
    const action = node.querySelector("[data-role=action]");
    action.textContent = p.action ?? "-";
    action.classList.toggle("unknown", p.unknown);
    node.querySelector("[data-role=confidence]").textContent = p.confidence != null ? `confidence ${p.confidence.toFixed(2)}` : "";
    node.querySelector("[data-role=since]").textContent = p.since_s != null ? `for ${p.since_s.toFixed(1)} s` : "";
    drawTimeline(node.querySelector("[data-role=timeline]"), p.timeline, 60);
    const behavior = node.querySelector("[data-role=behavior]");
    behavior.querySelector(".label").textContent = p.behavior ? `behavior ${p.behavior.label}` : "";
    behavior.querySelector("progress").value = p.behavior ? p.behavior.progress : 0;
    behavior.querySelector("progress").hidden = !p.behavior;
    const canvas = node.querySelector("[data-role=poses]");
    const ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    drawFigure(ctx, p.pose, state.bones, 90, 100, "#2b6cb0");
    drawFigure(ctx, robot ? robot.pose : null, state.bones, 270, 100, "#c05621");
  }
  for (const [id, node] of performers) {
    if (!seen.has(id)) { node.remove(); performers.delete(id); }
  }
  const robots = document.getElementById("robots");
  robots.innerHTML = state.robots.length ? "" : '<p class="quiet">no robot state yet</p>';
  for (const r of state.robots) {
    const p = document.createElement("p");
    p.dataset.robot = r.robot;
    p.textContent = `${r.robot}: ${r.command ?? "holding"}; tracking ${r.tracking_error_deg.toFixed(2)}°` +
      (r.imitation_rms_deg != null ? `, imitation ${r.imitation_rms_deg.toFixed(1)}° RMS` : "");
    robots.appendChild(p);
  }
  const rows = [];
  if (s.reachable) {
    for (const [kind, v] of Object.entries(s.latency_ms || {})) rows.push([`latency ${kind}`, `p50 ${v.p50} ms, p99 ${v.p99} ms`]);
    for (const [reason, n] of Object.entries(s.rejected || {})) rows.push([`rejected ${reason}`, n]);
    rows.push(["frames accepted", s.frames]);
  }
  rows.push(["dashboard streams", state.dashboard.streams]);
  document.getElementById("health").innerHTML = rows.map(([k, v]) => `<tr><td>${k}</td><td>${v}</td></tr>`).join("");
}

function poll() {
  fetch("api/state").then((r) => r.json()).then(render).catch(() => {}).finally(() => setTimeout(poll, 500));
}

if (window.EventSource) {
  const source = new EventSource("api/events");
  source.onmessage = (event) => render(JSON.parse(event.data));
  source.onerror = () => { document.getElementById("service").textContent = "dashboard unreachable: reconnecting..."; };
} else {
  poll();
}
