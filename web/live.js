// The live view's read-out and plots. The plots are uPlot charts fed from
// columnar arrays and redrawn once per animation frame (setData), so they
// keep up with the full data rate however often samples arrive. The angle
// is the server's; the page only colours it (grey while untrusted) and
// says why it is not trusted yet.
import { $ } from "./dom.js";
import { isReferenced, isTrusted } from "./definitions.js";
import { fmt } from "./words.js";
import { showExercise } from "./exercise.js";
import { guideJoint } from "./assessment.js";
import { deviceProblem, OK_STATES, renderDevices } from "./devices.js";
import { adoptRecordingPatient } from "./records.js";
import { plotSize } from "./plots.js";

const WINDOW_S = 20;

/// Columns [t, ...values] trimmed to the last WINDOW_S seconds.
class Columns {
  constructor(n) { this.cols = Array.from({ length: n + 1 }, () => []); }
  push(t, values) {
    this.cols[0].push(t);
    values.forEach((v, i) => this.cols[i + 1].push(v));
  }
  trim(now) {
    const t = this.cols[0];
    let lo = 0, hi = t.length;
    while (lo < hi) { const m = (lo + hi) >> 1; if (t[m] < now - WINDOW_S) lo = m + 1; else hi = m; }
    if (lo > 0) this.cols.forEach((c) => c.splice(0, lo));
  }
}

// Encoder first, wide and light, so the angle drawn over it stays visible
// where the two agree (which is most of the time).
const live = new Columns(3);   // t, encoder, angle (provisional), angle (trusted)
const euler = new Columns(3);  // t, three Euler angles
let lastEncoder = null, now = 0, dirty = false;

function makePlot(el, series, yRange) {
  const opts = {
    ...plotSize(el),
    legend: { live: false },
    cursor: { show: false },
    scales: { x: { time: false }, y: { range: yRange } },
    axes: [
      // Ticks at whole seconds before now (not at the clock's multiples of
      // 5 s, which would label each tick up to half a second wrong).
      { splits: () => [20, 15, 10, 5, 0].map((k) => now - k), values: (u, ticks) => ticks.map((t) => `${Math.round(t - now)} s`) },
      { values: (u, ticks) => ticks.map((v) => `${v}°`), size: 56 },
    ],
    series: [{}, ...series.map((s) => ({ spanGaps: false, width: 2, ...s }))],
  };
  return new uPlot(opts, [[], ...series.map(() => [])], el);
}

const anglePlot = makePlot($("plot-angle"), [
  { label: "encoder", stroke: "#f87171", width: 5 },
  { label: "provisional", stroke: "#9ca3af", dash: [6, 4] },
  { label: "angle", stroke: "#0b63c5" },
], [-20, 160]);
const eulerPlot = makePlot($("plot-euler"), [
  { label: "Z / flexion", stroke: "#0b63c5" },
  { label: "X′ / carrying", stroke: "#16a34a" },
  { label: "Y″ / pronation", stroke: "#d97706" },
], [-180, 180]);

function frame() {
  if (dirty) {
    live.trim(now); euler.trim(now);
    anglePlot.setData(live.cols, false);
    anglePlot.setScale("x", { min: now - WINDOW_S, max: now });
    eulerPlot.setData(euler.cols, false);
    eulerPlot.setScale("x", { min: now - WINDOW_S, max: now });
    dirty = false;
  }
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);

/// Another station's feed begins: nothing of the last one's is shown (its
/// clock is another time base).
export function clearLive() {
  for (const c of [live, euler]) c.cols.forEach((col) => col.splice(0));
  lastEncoder = null;
  dirty = true;
  $("angle").textContent = "–";
  $("uncertainty").textContent = "";
  resetRom();
}

/// The live plots to their boxes' sizes (a hidden box has no size: a resize
/// while the view was hidden left them wrong).
export function resizeLivePlots() {
  for (const [p, el] of [[anglePlot, $("plot-angle")], [eulerPlot, $("plot-euler")]]) {
    if (el.offsetParent !== null) p.setSize(plotSize(el));
  }
}

let rom = null, methodStatus = null, lastFlags = 0, recording = null;

/// The live range of motion starts again (a new recording, a new reference).
export function resetRom() {
  rom = null;
  $("rom").textContent = "–";
  $("rom-span").textContent = "–";
}
$("btn-rom-reset").onclick = resetRom;

/// Whether the angles are measured from a reference pose now.
export const referencedNow = () => isReferenced(lastFlags);
/// The recording running (the server's status), or null.
export const recordingNow = () => recording;

function trustMessage(flags) {
  if (!isReferenced(flags)) return "Not calibrated yet: run the relative calibration with the arm still and extended.";
  const st = methodStatus || {};
  // After a board was replugged (server/src/pipeline/flexion/mod.rs, status).
  if (st.after_restart === "unrecoverable") {
    return "A board restarted while the elbow moved, and with the arm held this way the angle cannot be found again: Stop, then run the relative calibration (arm still and extended) and record again.";
  }
  if (st.after_restart === "checking") {
    return "A board restarted: checking the angle again — keep flexing and extending the elbow. Grey values are provisional.";
  }
  // A reference pose taken in movement, too blurred to trust anything
  // measured from it (server/src/pipeline/flexion/mod.rs, status).
  if (st.zero_blocks_trust === true) {
    const off = typeof st.zero_uncertainty_deg === "number" ? ` by up to ${st.zero_uncertainty_deg.toFixed(1)}°` : "";
    return `The reference pose was taken while the arm moved (nothing was still), so its zero may be off${off} and the values stay grey: with the arm still and extended, run the relative calibration again.`;
  }
  const moved = st.movement_s ? ` (${st.movement_s.toFixed(0)} s of movement so far)` : "";
  // The forearm-rotation angle (server/src/pipeline/pronation.rs, status).
  if (st.zero_set === false) {
    return "Pronation–supination: upper arm against the side, elbow bent to 90°, thumb up — hold still a second (that is 0°).";
  }
  if (st.zero_set === true) {
    return `Learning the forearm's axis: turn the palm down and up as far as it goes${moved}. Grey values are provisional.`;
  }
  return `Learning the elbow's axis: flex and extend the elbow fully a few times${moved}. Grey values are provisional.`;
}

/// A joint sample from the live feed.
export function onJoint(m) {
  now = m.t;
  lastFlags = m.flags;
  const trusted = isTrusted(m.flags);
  const enc = lastEncoder && now - lastEncoder.t < 0.3 ? lastEncoder.deg : null;
  live.push(m.t, [enc, trusted ? null : m.angle_deg, trusted ? m.angle_deg : null]);
  euler.push(m.t, m.euler_deg);
  dirty = true;
  $("angle").textContent = fmt(m.angle_deg);
  $("angle").classList.toggle("provisional", !trusted);
  // The method's own standard deviation, where it gives one.
  $("uncertainty").textContent = m.uncertainty_deg == null ? "" : ` ± ${fmt(m.uncertainty_deg)}°`;
  if (trusted && isReferenced(m.flags)) {
    rom = rom ? [Math.min(rom[0], m.angle_deg), Math.max(rom[1], m.angle_deg)] : [m.angle_deg, m.angle_deg];
    $("rom").textContent = fmt(rom[1] - rom[0], 0);
    $("rom-span").textContent = `${fmt(rom[0], 0)}° to ${fmt(rom[1], 0)}°`;
  }
  $("trust").hidden = trusted;
  if (!trusted) $("trust").textContent = trustMessage(m.flags);
  showExercise(m, trusted);
  guideJoint(m, trusted);
}

/// An encoder sample from the live feed (drawn with the next joint sample).
export function onEncoder(m) {
  lastEncoder = { t: m.t, deg: m.angle_deg };
}

/// The server's status (every 0.5 s on the live feed, and on a reload).
export function showStatus(s) {
  methodStatus = s.method_status || null;
  const r = s.recording;
  recording = r || null;
  renderDevices(s.devices);
  // The calibration state at a glance: the reference pose (each board's
  // gyroscopes are in the devices table).
  $("reference-state").textContent = s.reference_deg != null
    ? "Reference pose: set. Angles are measured from it."
    : "Reference pose: not set. Run the relative calibration with the arm still and fully extended.";
  $("reference-state").classList.toggle("warn", s.reference_deg == null);
  const problems = s.devices.filter((d) => !OK_STATES.includes(d.state)).map((d) => deviceProblem(d, !!r));
  if (r && r.error) {
    const why = r.error.includes("disk full") ? "the disk is full: free space (delete old sessions, or files on this computer)"
      : r.error.includes("locked") ? "another program holds the database: close it"
      : r.error.includes("unavailable") ? "the database server does not answer (restarting, or the network to it is down)" : r.error;
    problems.push(`The database is not taking the recording now, ${why}. ${r.rows_pending} rows are kept in memory and will be written as soon as it works again.`);
  }
  $("alert").hidden = problems.length === 0;
  $("alert").textContent = problems.join(" ");
  if (r) adoptRecordingPatient(r.session_id);
  $("rec").hidden = !r;
  $("rec-info").textContent = r ? `session ${r.session_id}` : "";
  $("btn-start").disabled = !!r;
  $("btn-stop").disabled = !r;
  $("method-label").textContent = { flexion: "elbow flexion", pronation: "forearm rotation (pronation +, supination −)" }[s.method] || "total angle (thesis)";
  if (document.activeElement !== $("algorithm")) $("algorithm").value = s.algorithm;
  if (document.activeElement !== $("joint-method")) $("joint-method").value = s.method;
}
