// place-web's three pages: the jobs list with the submit form, a job (live), the workers.
"use strict";

const ENDED = new Set(["placed", "not_placed", "failed", "cancelled"]);

async function api(path, init) {
  const r = await fetch(path, init);
  const body = r.headers.get("content-type")?.includes("json") ? await r.json() : await r.text();
  if (!r.ok) throw new Error((body && body.message) || `${r.status} ${r.statusText}`);
  return body;
}

function cell(row, text, cls) {
  const td = row.insertCell();
  td.textContent = text === null || text === undefined ? "–" : text;
  if (cls) td.className = cls;
  return td;
}

const num = (v, digits = 4) => (v === null || v === undefined ? "–" : (+v).toPrecision(digits));

function jobsPage() {
  const body = document.querySelector("#jobs tbody");
  const message = document.getElementById("jobs-message");
  async function refresh() {
    try {
      const jobs = await api("/api/jobs");
      body.replaceChildren();
      for (const j of jobs) {
        const row = body.insertRow();
        row.dataset.job = j.job_id;
        const a = document.createElement("a");
        a.href = `/jobs/${j.job_id}`;
        a.textContent = j.job_id;
        row.insertCell().append(a);
        cell(row, j.filename);
        cell(row, j.state, `state-${j.state}`);
        cell(row, j.iterations);
        cell(row, j.rollouts);
        cell(row, num(j.best_cost));
        cell(row, new Date(j.created_at * 1000).toLocaleString());
      }
      message.textContent = jobs.length ? "" : "No jobs yet.";
    } catch (e) {
      message.textContent = `Cannot list the jobs: ${e.message}`;
    }
  }
  const drop = document.getElementById("drop");
  const input = document.getElementById("demo");
  let dropped = null;
  drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
  drop.addEventListener("dragleave", () => drop.classList.remove("over"));
  drop.addEventListener("drop", (e) => {
    e.preventDefault();
    drop.classList.remove("over");
    dropped = e.dataTransfer.files[0] || null;
    if (dropped) drop.firstChild.textContent = `${dropped.name} (${dropped.size} bytes) `;
  });
  input.addEventListener("change", () => { dropped = null; });
  document.getElementById("submit").addEventListener("submit", async (e) => {
    e.preventDefault();
    const say = document.getElementById("submit-message");
    const file = dropped || input.files[0];
    if (!file) { say.textContent = "Choose or drop a CSV first."; say.className = "error"; return; }
    const options = {};
    for (const id of ["optimizer", "iterations", "seed", "worlds"]) {
      const v = document.getElementById(id).value.trim();
      if (v) options[id] = id === "optimizer" ? v : Number(v);
    }
    const tol = document.getElementById("jig_tolerance").value.trim();
    if (tol) options.jig_tolerance = tol.split(",").map(Number);
    const form = new FormData();
    form.append("demo", file, file.name);
    form.append("options", JSON.stringify(options));
    say.className = "muted";
    say.textContent = "Submitting…";
    try {
      const ack = await api("/api/jobs", { method: "POST", body: form });
      location.href = `/jobs/${ack.job_id}`;
    } catch (err) {
      say.className = "error";
      say.textContent = err.message;
    }
  });
  refresh();
  setInterval(refresh, 3000);
}

function jobPage() {
  const jobId = location.pathname.split("/").pop();
  const $ = (id) => document.getElementById(id);
  $("title").textContent = `Job ${jobId}`;
  for (const [id, query] of [
    ["urscript", "format=urscript"], ["urscript-movel", "format=urscript&motion=movel"],
    ["joints", "format=joints-csv"], ["json", "format=json"],
  ]) {
    $(id).href = `/api/jobs/${jobId}/export?${query}`;
  }
  const costs = { xs: [], best: [], current: [] };
  function drawCost() {
    $("cost").replaceChildren(lineChart(
      [{ name: "cost", xs: costs.xs, ys: costs.current }, { name: "best", xs: costs.xs, ys: costs.best }],
      { title: "cost per iteration (blue: current, green: best)", width: 720, height: 220, xLabel: "iteration", logY: true },
    ));
  }
  function showState(state) {
    $("state").textContent = state;
    $("state").className = `state-${state}`;
    document.body.dataset.state = state;
  }
  let ended = false;
  async function onEnd() {
    if (ended) return;
    ended = true;
    source.close();
    const shown = await api(`/api/jobs/${jobId}`);
    showState(shown.job.state);
    $("placed").textContent = shown.job.placed === null ? "–" : shown.job.placed ? "yes" : "no";
    if (shown.job.error) $("error").textContent = shown.job.error;
    $("cancel").disabled = true;
    if (shown.job.state === "placed" || shown.job.state === "not_placed") await showResult();
  }
  async function showResult() {
    try {
      const tr = await api(`/api/jobs/${jobId}/trajectories`);
      const box = $("trajectories");
      box.replaceChildren();
      tr.dofs.forEach((dof, k) => {
        const series = ["demo", "initial", "learned"].filter((n) => tr[n]).map((n) => ({ name: n, xs: tr.t_s, ys: tr[n].map((row) => row[k]) }));
        box.append(lineChart(series, { title: `${dof} [${tr.units[k]}]`, xLabel: "s" }));
      });
      if (tr.robustness && tr.robustness.envelope && tr.robustness.envelope.length) {
        $("robustness-section").hidden = false;
        const env = tr.robustness.envelope;
        $("robustness").replaceChildren(lineChart(
          [{ name: "share", xs: env.map((r) => r.scale), ys: env.map((r) => r.placed_share) }],
          { title: `placed share of fresh worlds at x the declared tolerance (validation ${num(tr.robustness.validation_placed_share, 2)})`, width: 520, xLabel: "x tolerance" },
        ));
      }
    } catch (e) {
      $("trajectories").textContent = `No trajectories: ${e.message}`;
    }
    const video = document.createElement("video");
    video.controls = true;
    video.muted = true;
    video.preload = "metadata";
    video.src = `/api/jobs/${jobId}/video`;
    video.id = "video";
    $("video-box").replaceChildren(video);
  }
  $("cancel").addEventListener("click", async () => {
    try { await api(`/api/jobs/${jobId}/cancel`, { method: "POST" }); } catch (e) { $("error").textContent = e.message; }
  });
  const source = new EventSource(`/api/jobs/${jobId}/events`);
  const onEvent = (e) => {
    const ev = JSON.parse(e.data);
    document.body.dataset.lastSeq = ev.seq;
    if (ev.kind === "submitted") showState("queued");
    if (ev.kind === "claimed") showState("running");
    if (ev.kind === "progress" && ev.data.iteration !== undefined) {
      $("iteration").textContent = ev.data.iteration;
      $("rollouts").textContent = ev.data.rollouts ?? "–";
      $("best-cost").textContent = num(ev.data.best_cost);
      $("placed").textContent = ev.data.placed ? "yes" : "not yet";
      costs.xs.push(ev.data.iteration);
      costs.best.push(ev.data.best_cost);
      costs.current.push(ev.data.current_cost ?? ev.data.best_cost);
      drawCost();
    }
    if (ev.kind === "finished" || ev.kind === "cancelled") onEnd();
  };
  for (const kind of ["submitted", "claimed", "progress", "checkpoint", "requeued", "finished", "cancelled"]) {
    source.addEventListener(kind, onEvent);
  }
  source.addEventListener("error", () => { if (!ended) $("error").textContent = "(live updates interrupted; reconnecting)"; });
}

function workersPage() {
  const body = document.querySelector("#workers tbody");
  const message = document.getElementById("workers-message");
  async function refresh() {
    try {
      const workers = await api("/api/workers");
      body.replaceChildren();
      for (const w of workers) {
        const row = body.insertRow();
        cell(row, w.worker_id);
        cell(row, w.host);
        cell(row, w.pid);
        cell(row, w.load_1m === undefined || w.load_1m === null ? null : w.load_1m.toFixed(2));
        cell(row, w.served);
        cell(row, w.answered ? "yes" : "no");
      }
      message.textContent = workers.length ? "" : "No sim worker is connected.";
    } catch (e) {
      message.textContent = `Cannot list the workers: ${e.message}`;
    }
  }
  refresh();
  setInterval(refresh, 2000);
}

// Who this visitor is towards the gateway (the user their token names), at the header's end.
api("/api/me")
  .then((me) => {
    const who = document.createElement("span");
    who.className = "who";
    who.id = "who";
    who.textContent = `as ${me.user}`;
    document.querySelector("header").append(who);
  })
  .catch(() => {});
