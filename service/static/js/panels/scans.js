// The queue, the running scan's progress (live from `scan.*` events) and its controls.

import { explain, get, items, post } from "../api.js";
import { ACTIVE, make, progressOf, utcTime } from "../records.js";
import { mayControl } from "../role.js";

let scans = [];
let current = null;
const listeners = [];

export function onScansChanged(fn) {
  listeners.push(fn);
}

export function allScans() {
  return scans;
}

function pickCurrent() {
  return (
    scans.find((s) => s.status === "running") ||
    scans.find((s) => s.status === "paused") ||
    scans.find((s) => s.status === "queued") ||
    null
  );
}

function renderQueue() {
  const table = document.getElementById("queue");
  const head = make("tr", {}, ...["id", "status", "plan", "sample", "points", "created", "note"].map((h) => make("th", {}, h)));
  const rows = scans.slice(0, 30).map((s) => {
    const [done, total] = progressOf(s);
    const plan = s.preset || "grid";
    const sample = s.sample?.material || s.sample?.name || "";
    return make("tr", { "data-scan": s.id },
      make("td", {}, s.id),
      make("td", {}, make("span", { class: `badge state-${s.status}` }, s.status)),
      make("td", {}, plan),
      make("td", {}, sample),
      make("td", {}, `${done}/${total}`),
      make("td", { class: "muted small" }, utcTime(s.created_at)),
      // why it waits (the control lock) or stopped (a fault, a pause)
      make("td", { class: "muted small", "data-reason": s.id }, s.reason || ""));
  });
  table.replaceChildren(make("thead", {}, head), make("tbody", {}, ...rows));
}

function renderCurrent() {
  const box = document.getElementById("current");
  const fill = document.getElementById("progress-fill");
  const label = document.getElementById("progress-text");
  const [pause, resume, abort] = ["pause", "resume", "abort"].map((id) => document.getElementById(id));
  if (!current) {
    box.textContent = "no scan running";
    fill.style.width = "0%";
    label.textContent = "";
    pause.disabled = resume.disabled = abort.disabled = true;
    return;
  }
  const [done, total] = progressOf(current);
  const pct = total ? (100 * done) / total : 0;
  box.replaceChildren(
    make("strong", {}, `scan ${current.id}`), " ",
    make("span", { class: `badge state-${current.status}`, id: "current-status" }, current.status),
    current.reason ? make("span", { class: "muted", id: "current-reason" }, ` — ${current.reason}`) : "");
  fill.style.width = `${pct.toFixed(1)}%`;
  fill.dataset.done = String(done);
  label.textContent = `${done} / ${total} points (${pct.toFixed(0)} %)`;
  const may = mayControl();
  pause.disabled = !may || !["running", "queued"].includes(current.status);
  resume.disabled = !may || !["paused", "interrupted", "failed"].includes(current.status);
  abort.disabled = !may || (!ACTIVE.has(current.status) && current.status !== "interrupted");
}

export async function refreshScans() {
  scans = items(await get("/api/v1/scans"));
  scans.sort((a, b) => Number(b.id) - Number(a.id));
  const keep = current && scans.find((s) => s.id === current.id);
  current = keep && (ACTIVE.has(keep.status)) ? keep : pickCurrent() || keep || null;
  renderQueue();
  renderCurrent();
  for (const fn of listeners) fn(scans);
}

// `scan.progress` / `scan.status` events: update in place, refetch the list on a status change.
export function onScanEvent(kind, data) {
  const id = data?.scan_id ?? data?.id;
  if (id === undefined) return;
  let scan = scans.find((s) => String(s.id) === String(id));
  if (!scan) {
    refreshScans();
    return;
  }
  const before = scan.status;
  if (data.status) scan.status = data.status;
  if (kind === "scan.progress") {
    // the event's total is done + pending when the run started
    const skipped = scan.points?.skipped ?? 0;
    scan.points = { done: data.done, pending: data.total - data.done, skipped, total: data.total + skipped };
  }
  if (kind === "scan.status") scan.reason = data.reason;
  if (!current || String(current.id) === String(id) || scan.status === "running") current = scan;
  renderQueue();
  renderCurrent();
  if (before !== scan.status) refreshScans();
  for (const fn of listeners) fn(scans, scan);
}

export function setupScanControls(report) {
  for (const action of ["pause", "resume", "abort"]) {
    document.getElementById(action).addEventListener("click", async () => {
      if (!current) return;
      if (action === "abort" && !confirm(`Abort scan ${current.id}? Stored points are kept.`)) return;
      try {
        const scan = await post(`/api/v1/scans/${current.id}/${action}`);
        report(`scan ${current.id}: ${scan?.status ?? action}`);
      } catch (err) {
        report(explain(err, `${action} scan ${current.id}`), true);
      }
      await refreshScans();
    });
  }
}
