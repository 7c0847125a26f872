"""The live view's one page: inline CSS and JS, nothing fetched from elsewhere.

It listens to ``/events`` (Server-Sent Events; the browser reconnects by
itself) and redraws from each state; the model picture is fetched from
``/model.svg`` only when the model changed, and inlined so that the next
step's symbols can be highlighted in it.
"""

PAGE = r"""<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>AGM live view</title>
<style>
  :root { --ok: #2e7d32; --bad: #c62828; --next: #1565c0; --muted: #607d8b; --line: #cfd8dc; }
  * { box-sizing: border-box; }
  body { margin: 0; font: 14px/1.4 "DejaVu Sans", Helvetica, Arial, sans-serif; color: #212121; background: #fafafa; }
  header { display: flex; gap: 1.5em; align-items: baseline; padding: .6em 1em; background: #263238; color: #eceff1; }
  header h1 { font-size: 1.2em; margin: 0; }
  header .conn { margin-left: auto; font-size: .9em; }
  .conn.live { color: #a5d6a7; } .conn.down { color: #ef9a9a; }
  main { display: grid; grid-template-columns: minmax(0, 3fr) minmax(18em, 2fr); gap: 1em; padding: 1em; }
  section { background: #fff; border: 1px solid var(--line); border-radius: 6px; padding: .6em .9em; margin-bottom: 1em; }
  h2 { font-size: 1em; margin: .1em 0 .5em; color: #37474f; } h2 .muted { font-weight: normal; font-size: .85em; }
  #graph svg { max-width: 100%; height: auto; }
  #graph g.node.next polygon, #graph g.node.next path { stroke: var(--next); stroke-width: 3.5; }
  table { border-collapse: collapse; width: 100%; }
  td, th { text-align: left; padding: .15em .5em; border-bottom: 1px solid #eceff1; vertical-align: top; }
  th { color: var(--muted); font-weight: normal; }
  ol { margin: 0; padding-left: 2em; }
  li.next { color: var(--next); font-weight: bold; }
  li.next::after { content: "  \2190 next"; font-weight: normal; }
  .params { color: var(--muted); font-weight: normal; }
  .badge { display: inline-block; padding: 0 .45em; border-radius: 3px; font-size: .85em; background: #eceff1; color: #37474f; }
  .achieved { background: #c8e6c9; color: var(--ok); } .failed { background: #ffcdd2; color: var(--bad); }
  #events { list-style: none; padding: 0; margin: 0; max-height: 28em; overflow-y: auto; }
  #events li { padding: .2em 0; border-bottom: 1px solid #eceff1; }
  #events .accepted { color: var(--ok); } #events .rejected { color: var(--bad); } #events .warn { color: #e65100; }
  #events li, #plan-head { overflow-wrap: anywhere; }
  #events .time { color: var(--muted); font-size: .85em; margin-right: .4em; }
  .reason { display: block; margin-left: 1.2em; color: #5d4037; }
  #agents li { list-style: none; } #agents { padding: 0; margin: 0; }
  .dot { display: inline-block; width: .6em; height: .6em; border-radius: 50%; background: var(--ok); margin-right: .4em; }
  pre { margin: 0; white-space: pre-wrap; font-size: .9em; }
  .muted { color: var(--muted); }
</style>
</head>
<body>
<header>
  <h1>AGM <span id="robot"></span></h1>
  <span>model <b id="version">–</b></span>
  <span id="mission-state" class="badge">–</span>
  <span id="conn" class="conn down">connecting…</span>
</header>
<main>
  <div>
    <section><h2>Model <span class="muted">(bold blue: the next step's symbols)</span></h2>
      <div id="graph" class="muted">no model yet</div></section>
    <section><h2>Symbols</h2><table id="symbols"><thead><tr><th>id</th><th>type</th><th>attributes</th></tr></thead>
      <tbody></tbody></table></section>
  </div>
  <div>
    <section><h2>Plan</h2><div id="plan-head" class="muted">no plan yet</div><ol id="plan"></ol></section>
    <section><h2>Agents alive</h2><ul id="agents"></ul></section>
    <section><h2>Events</h2><ul id="events"></ul></section>
    <section><h2>Mission</h2><pre id="mission" class="muted">–</pre></section>
  </div>
</main>
<script>
"use strict";
const $ = (sel) => document.querySelector(sel);
let state = null, svgSeq = -1;

function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}
function params(p) { return Object.entries(p).sort().map(([k, v]) => k + "=" + v).join(", "); }
function clock(t) { return new Date(t * 1000).toLocaleTimeString(); }

let svgBusy = false;
function drawModel(s) {
  // One picture in flight at a time; when it lands, catch up with the newest model.
  if (s.model_seq === svgSeq || svgBusy) return;
  const want = s.model_seq;
  svgBusy = true;
  fetch("/model.svg?seq=" + want).then((r) => r.text().then((t) => [r.ok, t])).then(([ok, t]) => {
    const g = $("#graph");
    if (ok) { g.innerHTML = t.slice(Math.max(0, t.indexOf("<svg"))); g.className = ""; }
    else { g.textContent = t; g.className = "muted"; }
    g.dataset.seq = String(want);
    svgSeq = want;
    highlight();
  }).catch(() => {}).finally(() => {
    svgBusy = false;
    if (state && state.model_seq !== svgSeq) setTimeout(() => drawModel(state), 200);
  });
}

function highlight() {
  document.querySelectorAll("#graph g.node.next").forEach((n) => n.classList.remove("next"));
  const step = state && state.plan && state.plan.steps[0];
  if (!step || state.plan.model_version !== state.version) return;
  for (const id of Object.values(step.params)) {
    const n = document.getElementById("s" + id);
    if (n) n.classList.add("next");
  }
}

function drawSymbols(m) {
  const body = $("#symbols tbody");
  body.replaceChildren();
  if (!m) return;
  for (const s of m.symbols) {
    const tr = el("tr");
    tr.dataset.id = s.id;
    tr.append(el("td", "", String(s.id)), el("td", "type", s.type),
              el("td", "muted", Object.entries(s.attributes).map(([k, v]) => k + "=" + v).join("  ")));
    body.append(tr);
  }
}

function drawPlan(p, version) {
  const head = $("#plan-head"), list = $("#plan");
  list.replaceChildren();
  if (!p) { head.textContent = "no plan yet"; return; }
  const stale = p.model_version !== version ? " (for v" + p.model_version + ", replanning…)" : "";
  head.textContent = p.mission_achieved ? "mission achieved at v" + p.model_version
    : p.status + ": " + p.steps.length + " steps, cost " + p.cost + (p.planner ? ", by " + p.planner : "") + stale;
  if (p.missing_agents.length) head.textContent += " — no agent for " + p.missing_agents.join(", ");
  if (p.message && p.status !== "solved") head.textContent += " — " + p.message;
  p.steps.forEach((s, i) => {
    const li = el("li", i === 0 ? "next" : "", s.rule + " ");
    li.append(el("span", "params", "(" + params(s.params) + ")"));
    list.append(li);
  });
}

const WARN = ["planner_fallback", "agents_missing"];

function describe(name, d) {
  const list = (v) => Array.isArray(v) ? v.join(", ") : String(v);
  if (name === "plan") {
    return "plan: " + d.status + ", " + d.steps + " steps, cost " + d.cost + (d.planner ? " (" + d.planner + ")" : "")
      + (d.missing_agents && d.missing_agents.length ? "; no agent for " + list(d.missing_agents) : "");
  }
  if (name === "agents_missing") return "no live agent for " + list(d.rules || []);
  const rest = Object.entries(d).filter(([k]) => k !== "text").map(([k, v]) => k + ": " + list(v));
  return name.replace(/_/g, " ") + (rest.length ? " — " + rest.join("; ") : "");
}

function drawEvents(events) {
  const list = $("#events");
  list.replaceChildren();
  for (const e of events.slice().reverse()) {
    const d = e.detail || {}, li = el("li");
    li.append(el("span", "time", clock(e.time) + " v" + e.version));
    if (e.event === "proposal_accepted") {
      li.className = "accepted";
      li.append("accepted proposal from " + (d.agent || "?") +
                (d.rules && d.rules.length ? ": " + d.rules.join(", ") : ""));
    } else if (e.event === "proposal_rejected") {
      li.className = "rejected";
      li.append("rejected proposal from " + (d.agent || "?") + " (" + (d.code || "?") + ")");
      li.append(el("span", "reason", d.reason || ""));
    } else {
      li.className = e.event.endsWith("_rejected") ? "rejected" : WARN.includes(e.event) ? "warn" : "";
      li.append(describe(e.event, d));
    }
    list.append(li);
  }
}

function drawAgents(alive) {
  const list = $("#agents");
  list.replaceChildren();
  for (const a of alive.filter((a) => a.role !== "tool")) {
    const li = el("li");
    li.dataset.name = a.name;
    li.append(el("span", "dot"), a.name + " ", el("span", "badge", a.role));
    list.append(li);
  }
}

function update(s) {
  state = s;
  $("#robot").textContent = s.robot;
  $("#version").textContent = s.version === null ? "–" : "v" + s.version;
  const ms = $("#mission-state");
  const done = s.plan && s.plan.mission_achieved && s.plan.model_version === s.version;
  ms.textContent = !s.plan ? "–" : done ? "mission achieved" : s.plan.status === "solved" ? "working" : s.plan.status;
  ms.className = "badge" + (done ? " achieved" : s.plan && !["solved", "cancelled"].includes(s.plan.status) ? " failed" : "");
  if (s.mission !== null) $("#mission").textContent = s.mission;
  drawModel(s); drawSymbols(s.model); drawPlan(s.plan, s.version); drawEvents(s.events); drawAgents(s.alive);
  highlight();
  document.body.dataset.seq = String(s.seq);
  document.body.dataset.version = s.version === null ? "" : String(s.version);
  document.body.dataset.modelSeq = String(s.model_seq);
}

function connect() {
  if (!window.EventSource) {                       // no SSE: poll
    const poll = () => fetch("/state.json").then((r) => r.json()).then(update).finally(() => setTimeout(poll, 1000));
    return poll();
  }
  const es = new EventSource("/events");
  es.onopen = () => { $("#conn").textContent = "live"; $("#conn").className = "conn live"; };
  es.onerror = () => { $("#conn").textContent = "reconnecting…"; $("#conn").className = "conn down"; };
  es.onmessage = (m) => update(JSON.parse(m.data));
}
connect();
</script>
</body>
</html>
"""
