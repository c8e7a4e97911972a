// Gonio dashboard. One WebSocket carries everything live; fetch() drives
// the buttons. The live plots are uPlot charts fed from columnar arrays and
// redrawn once per animation frame (setData), so they keep up with the full
// data rate however often samples arrive. Nothing here holds state the
// server does not: a reload picks the session up where it is.
import { exerciseTarget, setupPatientView, showExercise, unlockAudio } from "./exercise.js";
import { count, exerciseCounts, extensionText, fmt, movementName } from "./words.js";
import { guideJoint, guidedRecordingStopped, guideRepetition, setupGuidedAssessment } from "./assessment.js";
import { go, labelTableCells, startRouter } from "./views.js";
import { emptyRow, fill, h } from "./dom.js";
import { defs, isReferenced, isTrusted, loadDefinitions } from "./definitions.js";

const WINDOW_S = 20;
const $ = (id) => document.getElementById(id);
const ROLE_NAMES = { upper_arm: "upper arm", forearm: "forearm", encoder: "encoder" };
const OK_STATES = ["streaming", "connected", "calibrating", "connecting"];
const GYRO_CAL_SAMPLES = 1000;


// ---- live plots ----------------------------------------------------------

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

function plotSize(el) {
  const w = el.clientWidth || 600;
  return { width: w, height: el.classList.contains("small") ? 170 : 260 };
}

function makePlot(el, series, yRange) {
  const opts = {
    ...plotSize(el),
    legend: { live: false },
    cursor: { show: false },
    scales: { x: { time: false }, y: { range: yRange } },
    axes: [
      { values: (u, ticks) => ticks.map((t) => `${(t - now).toFixed(0)} s`) },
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
/// The plots to their boxes' sizes: on a resize, and when a view is shown
/// again (a hidden box has no size, so a resize meanwhile left them wrong).
function resizePlots() {
  for (const [p, el] of [[anglePlot, $("plot-angle")], [eulerPlot, $("plot-euler")], [sessionPlot, $("plot-session")]]) {
    if (p && el.offsetParent !== null) p.setSize(plotSize(el));
  }
}
window.addEventListener("resize", resizePlots);

// ---- live messages ------------------------------------------------------

let rom = null, methodStatus = null, status = null;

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
  const moved = st.movement_s ? ` (${st.movement_s.toFixed(0)} s of movement so far)` : "";
  return `Learning the elbow's axis: flex and extend the elbow fully a few times${moved}. Grey values are provisional.`;
}

let lastFlags = 0;
function onJoint(m) {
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

function deviceProblem(d) {
  const who = d.role ? ROLE_NAMES[d.role] || d.role : d.port;
  const what = d.state === "unplugged" ? "is unplugged" : d.state === "not answering" ? "stopped answering" : `reports ${d.state}`;
  const rec = status && status.recording ? " The recording goes on and marks the gap." : "";
  return `${who} (${d.port}) ${what}${d.last_error ? `: ${d.last_error}` : ""}. Check its cable and that the board is powered (LED on); it reconnects by itself.${rec}`;
}

function showStatus(s) {
  status = s;
  methodStatus = s.method_status || null;
  renderDevices(s.devices);
  // The calibration state at a glance: the reference pose (each board's
  // gyroscopes are in the devices table).
  $("reference-state").textContent = s.reference_deg != null
    ? "Reference pose: set. Angles are measured from it."
    : "Reference pose: not set. Run the relative calibration with the arm still and fully extended.";
  $("reference-state").classList.toggle("warn", s.reference_deg == null);
  const problems = s.devices.filter((d) => !OK_STATES.includes(d.state)).map(deviceProblem);
  const r = s.recording;
  if (r && r.error) {
    const why = r.error.includes("disk full") ? "the disk is full: free space (delete old sessions, or files on this computer)"
      : r.error.includes("locked") ? "another program holds the database: close it" : r.error;
    problems.push(`The database is not taking the recording now, ${why}. ${r.rows_pending} rows are kept in memory and will be written as soon as it works again.`);
  }
  $("alert").hidden = problems.length === 0;
  $("alert").textContent = problems.join(" ");
  if (r && !$("patient").value && patients.length) adoptRecordingPatient(r.session_id);
  $("rec").hidden = !r;
  $("rec-info").textContent = r ? `session ${r.session_id}` : "";
  $("btn-start").disabled = !!r;
  $("btn-stop").disabled = !r;
  $("method-label").textContent = s.method === "flexion" ? "elbow flexion" : "total angle (thesis)";
  if (document.activeElement !== $("algorithm")) $("algorithm").value = s.algorithm;
  if (document.activeElement !== $("joint-method")) $("joint-method").value = s.method;
}

let calibrating = new Set();
/// Rows keyed by port, rebuilt only when what their controls show changes
/// (role, kind, a calibration running); the live figures update in place,
/// so a focused button or an open role menu survives the 2 Hz updates.
function renderDevices(devices) {
  const body = $("devices");
  const seen = new Set();
  devices.forEach((d, i) => {
    seen.add(d.port);
    const cal = d.gyro_calibration;
    const sig = [d.kind, d.role, calibrating.has(d.port), cal && cal.status, cal && cal.std_dps && cal.std_dps.join()].join("|");
    let tr = [...body.rows].find((r) => r.dataset.port === d.port);
    if (!tr || tr.dataset.sig !== sig) {
      const fresh = document.createElement("tr");
      fresh.dataset.port = d.port;
      fresh.dataset.sig = sig;
      const roles = d.kind === "encoder" ? ["encoder"] : ["upper_arm", "forearm"];
      const roleSel = h("select", { dataset: { role: d.port }, "aria-label": `Role of ${d.port}` },
        h("option", { value: "" }, "—"), roles.map((r) => h("option", { value: r }, ROLE_NAMES[r])));
      roleSel.value = roles.includes(d.role) ? d.role : "";
      const calText = d.kind === "encoder" ? "–" : calibrating.has(d.port) ? "keep the board still (≈10 s)…"
        : cal ? `${cal.status}${cal.std_dps ? `, noise ${fmt(Math.max(...cal.std_dps), 3)} °/s` : ""}` : "not calibrated";
      const calBtn = d.kind === "imu"
        ? h("button", { dataset: { cal: d.port }, disabled: calibrating.has(d.port), "aria-label": `Calibrate the gyroscope of ${d.port}` }, "Calibrate")
        : null;
      fill(fresh, h("td", {}, d.port), h("td", {}, roleSel), h("td", { "data-f": "state" }), h("td", { "data-f": "rate" }),
        h("td", { "data-f": "errors", title: "CRC and frame errors / lost samples" }), h("td", {}, calText, calBtn && " ", calBtn),
        h("td", {}, h("button", { dataset: { disconnect: d.port } }, "Disconnect")));
      if (tr) {
        if (tr.contains(document.activeElement) && document.activeElement.tagName === "SELECT") return;
        tr.replaceWith(fresh);
      } else {
        body.insertBefore(fresh, body.rows[i] || null);
      }
      tr = fresh;
    }
    const state = tr.querySelector('[data-f="state"]');
    state.textContent = d.state;
    state.className = OK_STATES.includes(d.state) ? "" : "bad";
    tr.querySelector('[data-f="rate"]').textContent = d.rate_hz ? `${fmt(d.rate_hz)} Hz` : "–";
    tr.querySelector('[data-f="errors"]').textContent = `${d.crc_errors + d.frame_errors} / ${d.dropped_samples}`;
  });
  [...body.rows].filter((r) => !seen.has(r.dataset.port)).forEach((r) => r.remove());
}

let socket = null;
function connect() {
  if (!me) return;
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/api/live`);
  socket = ws;
  ws.onopen = () => { $("conn").textContent = "live"; $("conn").className = "pill ok"; };
  ws.onclose = async () => {
    if (socket !== ws) return;
    socket = null;
    $("conn").textContent = "server unreachable — retrying"; $("conn").className = "pill bad";
    // Refused because the login ended? Then log in again, not retry.
    const r = await fetch("/api/me").catch(() => null);
    if (r && r.status === 401) { showGate("Your login has ended; log in again."); return; }
    setTimeout(connect, 1000);
  };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    switch (m.type) {
      case "joint": onJoint(m); break;
      case "encoder": lastEncoder = { t: m.t, deg: m.angle_deg }; break;
      case "status": showStatus(m.status); break;
      case "reference_progress": {
        const total = Number($("reference-seconds").value);
        $("reference-progress").hidden = false;
        $("reference-progress").max = total;
        $("reference-progress").value = total - m.remaining_s;
        $("guidance").textContent = `Keep the arm still and fully extended… ${Math.ceil(m.remaining_s)} s`;
        break;
      }
      case "device_fault": showMessage(`${m.port}: ${m.fault}`, true); break;
      case "recording":
        loadSessions();
        if (m.state === "stopped") guidedRecordingStopped(m.session_id);
        break;
      case "repetition": guideRepetition(m); break;
      case "lagged": showMessage(`This screen fell behind and skipped ${m.missed} updates; the recording is complete.`); break;
      case "logged_out": showGate("Your login has ended; log in again. The recording, if any, goes on."); break;
    }
  };
}

// ---- buttons -------------------------------------------------------------

function showMessage(text, bad = false) {
  $("message").textContent = text;
  $("message").classList.toggle("bad", bad);
}
/// What concerns no one form and must be seen in any view (the server not
/// answering; an error of an action outside the live view that has no line
/// of its own); cleared by the next request that gets an answer.
function showNotice(text) {
  $("notice").textContent = text;
  $("notice").hidden = !text;
}

class HttpError extends Error {
  constructor(status, message) { super(message); this.status = status; }
}
/// Every request goes through here: errors are shown, a 401 brings the
/// login back (the page stays as it is behind it).
/// A request; a refusal is shown at `saidAt` (the id of the line under the
/// form it concerns) or, without one, in the page's message line.
async function call(method, path, body, saidAt) {
  let r;
  try {
    r = await fetch(path, {
      method, headers: { "content-type": "application/json" }, body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch {
    showNotice("The Gonio server does not answer: check that it is running on this computer (the recording, if any, goes on there).");
    throw new HttpError(0, "no answer");
  }
  const v = await r.json().catch(() => ({}));
  if (!$("notice").hidden) showNotice("");
  if (r.status === 401) { showGate("Your login has ended; log in again."); throw new HttpError(401, v.error); }
  if (!r.ok) {
    const why = v.error || `the server refused (${r.status})`;
    if (saidAt) say(saidAt, why, true);
    else if (route.view === "live") showMessage(why, true);
    else showNotice(why);
    throw new HttpError(r.status, why);
  }
  return v;
}
// An error a request met is shown where it happened (above); a handler
// that does not catch it has nothing more to do, and the page no longer
// reports it as an uncaught error.
window.addEventListener("unhandledrejection", (e) => { if (e.reason instanceof HttpError) e.preventDefault(); });
const post = (path, body, saidAt) => call("POST", path, body || {}, saidAt);
/// What a form's action did, on the line under it: an error in red, and
/// gone (or replaced) once the action succeeds.
function say(id, text, bad = false) {
  $(id).textContent = text;
  $(id).classList.toggle("bad", bad);
}
const getJson = (path) => call("GET", path);

$("btn-frequency").onclick = async () => {
  showMessage("Measuring the sampling frequency for 5 s…");
  const v = await post("/api/acquisition/frequency", { seconds: 5 });
  showMessage(v.boards.map((b) => `${ROLE_NAMES[b.role] || b.port}: ${b.rate_hz ? b.rate_hz.toFixed(2) : "–"} Hz`).join(", "));
};
$("btn-reset-calibration").onclick = async () => {
  if (!confirm("Forget the reference pose and both boards' gyroscope calibrations? Calibrate again before recording.")) return;
  try {
    await post("/api/acquisition/reset-calibration");
    showMessage("Calibration reset: calibrate each board's gyroscope and take the reference pose again.");
  } catch (e) {
    showMessage(`Not reset: ${e.message}`, true);
  }
};
$("btn-reference").onclick = async () => {
  const seconds = Number($("reference-seconds").value);
  rom = null;
  $("btn-reference").disabled = true;
  $("guidance").textContent = `Keep the arm still and fully extended… ${seconds} s`;
  try {
    await post("/api/acquisition/relative-calibration", { seconds });
    showMessage("Reference pose set: 0° is the pose just held.");
  } finally {
    $("btn-reference").disabled = false;
    $("guidance").textContent = "";
    $("reference-progress").hidden = true;
  }
};
$("btn-rom-reset").onclick = () => { rom = null; $("rom").textContent = "–"; $("rom-span").textContent = "–"; };
setupPatientView();
/// Starts a recording with the session fields on the page, `over` taking
/// precedence (the guided assessment's side, movement and protocol).
async function startRecording(over = {}) {
  const pid = $("patient").value;
  // Guards: a recording nobody can find later, or angles with no reference.
  if (!pid && !confirm("No patient is chosen: record anyway? The session will belong to no patient.")) return null;
  if (!isReferenced(lastFlags) && !confirm("The reference pose is not set (Relative calibration): the angles will be untrusted until it is. Record anyway?")) return null;
  unlockAudio();
  const exercise = exerciseTarget();
  const v = await post("/api/acquisition/start", {
    ...(exercise ? { exercise } : {}),
    patient_id: pid ? Number(pid) : null,
    side: $("side").value,
    movement: $("movement").value,
    configuration: $("configuration").value,
    inclination_deg: Number($("inclination").value),
    notes: $("notes").value,
    ...over,
  });
  rom = null;
  showMessage(`Recording session ${v.session_id}.`);
  loadSessions();
  return v.session_id;
}
$("btn-start").onclick = () => startRecording();
// One Stop per recording: a second click while the first is on its way
// (or just answered) would only be told "not recording".
let stopping = false;
async function stopRecording() {
  if (stopping) return null;
  stopping = true;
  $("btn-stop").disabled = true;
  try {
    const v = await post("/api/acquisition/stop");
    showMessage(`Session ${v.session_id} saved (${v.rows_written} rows).`);
    await loadSessions();
    return v.session_id;
  } finally {
    stopping = false;
  }
}
$("btn-stop").onclick = async () => {
  const id = await stopRecording();
  if (id !== null) { showSession(id); loadProgress(); }
};
setupGuidedAssessment({
  start: (over) => startRecording(over),
  stop: () => stopRecording(),
  done: (id) => { showSession(id); loadProgress(); },
});
$("algorithm").onchange = (e) => post("/api/acquisition/algorithm", { algorithm: e.target.value });
$("joint-method").onchange = (e) => post("/api/acquisition/method", { method: e.target.value });
$("btn-connect").onclick = async () => {
  await post("/api/devices", { port: $("port").value.trim() });
  showMessage(`Connecting ${$("port").value.trim()}…`);
};
$("btn-ports").onclick = async () => {
  const v = await getJson("/api/ports");
  const ports = v.ports || v.items || v;
  fill($("ports"), (Array.isArray(ports) ? ports : []).map((p) => h("option", { value: p.port || p })));
  showMessage(Array.isArray(ports) && ports.length ? `Found: ${ports.map((p) => p.port || p).join(", ")}` : "No serial ports found.");
};
$("devices").onclick = async (e) => {
  const cal = e.target.dataset.cal, disc = e.target.dataset.disconnect;
  if (cal) {
    calibrating.add(cal);
    if (status) renderDevices(status.devices);
    try {
      // 1000 samples: about 10 s at 104 Hz, still long enough for a bias
      // below the noise (the firmware's own default, 4000, takes ~40 s).
      const v = await post("/api/devices/gyro-calibration", { port: cal, samples: GYRO_CAL_SAMPLES });
      showMessage(`${cal}: gyroscope calibration ${v.status || "done"}.`);
    } finally { calibrating.delete(cal); }
  } else if (disc) {
    await post("/api/devices/disconnect", { port: disc });
  }
};
$("devices").onchange = (e) => {
  const port = e.target.dataset.role;
  if (port && e.target.value) call("PUT", "/api/devices/role", { port, role: e.target.value });
};

// ---- patients, sessions, progress -------------------------------------

let patients = [];
async function loadPatients() {
  const v = await getJson("/api/patients?limit=500");
  patients = v.items;
  const keep = $("patient").value;
  fill($("patient"), h("option", { value: "" }, "— none —"), patients.map((p) => h("option", { value: String(p.id) }, p.name)));
  $("patient").value = keep;
}
$("btn-add-patient").onclick = async () => {
  const name = $("new-patient").value.trim();
  if (!name) { $("patient-error").textContent = "Type a name or a pseudonymous code first."; return; }
  const same = patients.find((p) => p.name.trim().toLowerCase() === name.toLowerCase());
  if (same && !confirm(`A patient named “${same.name}” is already recorded${same.code ? ` (MRN ${same.code})` : ""}. Add another patient of the same name?`)) {
    showMessage(`Not added: “${same.name}” exists; choose it in the list.`);
    return;
  }
  const body = { name, sex: $("np-sex").value, side: $("np-side").value };
  for (const [field, id] of [["code", "np-code"], ["date_of_birth", "np-dob"], ["diagnosis", "np-diagnosis"]]) {
    const v = $(id).value.trim();
    if (v) body[field] = v;
  }
  $("patient-error").textContent = "";
  let p;
  try {
    p = await post("/api/patients", body);
  } catch (e) {
    // Next to the form it is about (the message box above says it too).
    $("patient-error").textContent = `The patient was not added: ${e.message}.`;
    return;
  }
  for (const id of ["new-patient", "np-code", "np-dob", "np-diagnosis"]) $(id).value = "";
  $("np-details").open = false;
  await loadPatients();
  $("patient").value = String(p.id);
  $("patient").dispatchEvent(new Event("change"));
};
// The selected patient's record in one line, and the side to measure
// preset to the affected one (the therapist changes it for the other arm).
function showPatientInfo() {
  const p = patients.find((x) => String(x.id) === $("patient").value);
  if (!p) { $("patient-info").textContent = ""; return; }
  const parts = [p.code ? `MRN ${p.code}` : null, p.date_of_birth ? `born ${p.date_of_birth}` : null,
    p.sex !== "unspecified" ? p.sex : null, `affected side ${p.side}`, p.diagnosis || null];
  $("patient-info").textContent = parts.filter(Boolean).join(" · ");
  $("side").value = p.side;
}
$("patient").onchange = () => {
  sessionStorage.setItem("gonio.patient", $("patient").value);
  showPatientInfo();
  loadSessions();
  loadProgress();
};

/// After a reload mid-recording: the page shows the patient being recorded.
let adopted = null;
async function adoptRecordingPatient(sessionId) {
  if (adopted === sessionId) return;
  adopted = sessionId;
  const s = await getJson(`/api/sessions/${sessionId}`);
  if (s.patient_id && !$("patient").value) {
    $("patient").value = String(s.patient_id);
    $("patient").dispatchEvent(new Event("change"));
  }
}

async function loadSessions() {
  const pid = $("patient").value;
  const v = await getJson(`/api/sessions?limit=50${pid ? `&patient_id=${pid}` : ""}`);
  const names = Object.fromEntries(patients.map((p) => [p.id, p.name]));
  $("sessions-filter").textContent = pid ? `of ${names[pid] || "this patient"}` : "(all patients)";
  const rows = v.items.map((s) => {
    const sess = s.validation[0];
    return h("tr", {}, h("td", {}, s.id), h("td", {}, names[s.patient_id] || "–"), h("td", {}, localTime(s.started_at)),
      h("td", {}, s.status), h("td", {}, `${s.configuration} ${s.inclination_deg}° · ${s.method}`),
      h("td", {}, s.range_of_motion ? `${fmt(s.range_of_motion.rom_deg, 0)}°` : "–"), h("td", {}, sess ? `${fmt(sess.rmse_deg, 2)}°` : "–"),
      h("td", {}, h("button", { dataset: { open: s.id } }, "View")));
  });
  fill($("sessions"), rows.length ? rows : emptyRow(8, "No sessions yet."));
}
$("sessions").onclick = (e) => { if (e.target.dataset.open) showSession(Number(e.target.dataset.open)); };

/// Joins two (t, v) series on one sorted time axis (uPlot's columns).
// Stored times are UTC (RFC 3339); people read their own clock's.
const TIME_ZONE = Intl.DateTimeFormat().resolvedOptions().timeZone || "local time";
function localTime(iso, withTime = true) {
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  return withTime ? d.toLocaleString([], { dateStyle: "medium", timeStyle: "short" }) : d.toLocaleDateString([], { dateStyle: "medium" });
}

// The two streams on one time axis, in seconds from the session's first
// sample (the stored times are the server's clock since it started).
function join(a, b) {
  const t = [], va = [], vb = [];
  const t0 = Math.min(a.t.length ? a.t[0] : Infinity, b.t.length ? b.t[0] : Infinity);
  let i = 0, j = 0;
  while (i < a.t.length || j < b.t.length) {
    if (j >= b.t.length || (i < a.t.length && a.t[i] <= b.t[j])) { t.push(a.t[i] - t0); va.push(a.deg[i]); vb.push(null); i++; }
    else { t.push(b.t[j] - t0); va.push(null); vb.push(b.deg[j]); j++; }
  }
  return [t, va, vb];
}

let sessionPlot = null, openId = null, openVersion = null;
/// A session's page at its own address (`#/sessions/ID`, web/views.js):
/// the router opens it; already there, it is opened again (fresh figures).
function showSession(id) {
  if (location.hash === `#/sessions/${id}`) openSession(id);
  else go(`#/sessions/${id}`);
}

/// What an address asks for beyond its view (see web/views.js).
function onRoute(route) {
  if (route.session && route.session !== openId) openSession(route.session).catch(() => {});
  if (route.patient && String(route.patient) !== $("patient").value &&
      patients.some((p) => p.id === route.patient)) {
    $("patient").value = String(route.patient);
    $("patient").onchange();
  }
}

async function openSession(id) {
  if (id !== openId) say("sv-said", "");
  openId = id;
  const [s, sum, res] = await Promise.all([
    getJson(`/api/sessions/${id}`), getJson(`/api/sessions/${id}/summary`), getJson(`/api/sessions/${id}/results`),
  ]);
  $("session-view").hidden = false;
  $("sv-id").textContent = `#${id}`;
  openVersion = s.version;
  $("sv-notes").value = s.notes;
  const r = sum.range_of_motion;
  $("sv-report").href = `report.html?session=${id}`;
  $("sv-exercise").hidden = !s.exercise;
  if (s.exercise) $("sv-exercise").textContent = exerciseText(s.exercise);
  const movement = movementName(s.movement);
  $("sv-info").textContent = `${localTime(s.started_at)} (${TIME_ZONE}) · ${s.side ? `${s.side} elbow` : "side not recorded"}, ${movement} · ` +
    `${s.configuration} at ${s.inclination_deg}° · ` +
    `${s.algorithm} / ${s.method} · ${s.status}` + (r ? ` · range of motion ${fmt(r.rom_deg, 0)}° (${fmt(r.min_deg, 0)}° to ${fmt(r.max_deg, 0)}°)` : "") +
    (s.notes ? ` · ${s.notes}` : "");
  // The streams as the server names them (GET /api/definitions), the
  // joint angles first.
  const streams = [...defs.streams].sort((a, b) => (b === "joint") - (a === "joint"));
  fill($("sv-exports"), streams.map((st) => [h("a", { href: `/api/sessions/${id}/export?format=csv&stream=${st}`, download: `session-${id}-${st}.csv` }, `${st}.csv`), " "]),
    h("a", { href: `/api/sessions/${id}/export?format=json`, download: `session-${id}.json` }, "all (JSON)"));
  const results = (res.items || []).filter((x) => !x.segment.startsWith("rep-")).map((x) =>
    h("tr", {}, [x.segment, x.algorithm, x.method, fmt(x.rmse_deg, 2), fmt(x.mean_error_deg, 2), fmt(x.max_error_deg, 2), fmt(x.correlation, 4)]
      .map((c) => h("td", {}, c))));
  fill($("sv-results"), results.length ? results : emptyRow(7, "Not validated yet."));
  // What the validation found besides the figures: how many trusted
  // samples it scored and how far apart the encoder and the angle were.
  const whole = (res.items || []).find((x) => x.segment === "session");
  let found = "";
  if (whole) {
    try {
      const d = JSON.parse(whole.details);
      found = `Scored ${d.samples ?? "?"} trusted samples` +
        (d.untrusted_fraction !== undefined ? ` (${fmt(100 * d.untrusted_fraction, 0)} % of the movement untrusted, left out)` : "") +
        (d.encoder_lag_s !== undefined ? `; encoder ${fmt(1000 * d.encoder_lag_s, 1)} ms from the angle` : "") + ".";
    } catch { found = ""; }
  }
  $("sv-validation").textContent = found;
  showAssessment(id);
  const el = $("plot-session");
  if (sessionPlot) sessionPlot.destroy();
  sessionPlot = new uPlot({
    ...plotSize(el),
    scales: { x: { time: false } },
    axes: [{ values: (u, ticks) => ticks.map((t) => `${t.toFixed(0)} s`) }, { values: (u, ticks) => ticks.map((v) => `${v}°`), size: 56 }],
    series: [{ label: "time", value: (u, v) => (v == null ? "–" : `${v.toFixed(2)} s`) },
      { label: "angle", stroke: "#0b63c5", width: 1.5, spanGaps: true, value: (u, v) => (v == null ? "–" : `${fmt(v)}°`) },
      { label: "encoder", stroke: "#e11d48", width: 1.5, spanGaps: true, value: (u, v) => (v == null ? "–" : `${fmt(v)}°`) }],
  }, join(sum.joint, sum.encoder), el);
  $("session-view").scrollIntoView({ behavior: "smooth", block: "start" });
}
/// A stored exercise in one line (its counts exist once it was stopped).
function exerciseText(x) {
  const t = x.target;
  return `Exercise: reach ${t.target_deg}° (within ${t.band_deg}°), hold ${t.hold_s} s: ${exerciseCounts(x)}.`;
}
// The session's assessment: repetitions found by the server, the figures a
// therapist reports, each against the norms with their sources. Built with
// textContent: nothing from the server is parsed as HTML.
async function showAssessment(id) {
  const out = $("sv-assessment"), reps = $("sv-reps"), norms = $("sv-norms");
  reps.replaceChildren();
  norms.textContent = "";
  const r = await fetch(`/api/sessions/${id}/assessment`);
  const v = await r.json().catch(() => ({}));
  if (!r.ok) {
    out.textContent = r.status === 422 ? `Nothing to assess: ${v.error}.` : `The assessment could not be loaded (${v.error || r.status}).`;
    return;
  }
  const ext = extensionText(v);
  out.textContent = `${count(v.repetitions.length, "repetition")} · maximum flexion ${fmt(v.max_flexion_deg, 0)}° · ${ext} · arc ${fmt(v.arc_deg, 0)}°` +
    (v.untrusted_share > 0 ? ` · ${fmt(100 * v.untrusted_share, 0)} % of the session untrusted, not counted` : "");
  v.repetitions.forEach((x, i) => {
    const tr = document.createElement("tr");
    for (const text of [String(i + 1), fmt(x.start_deg, 0), fmt(x.peak_deg, 0), fmt(x.end_deg, 0), fmt(x.peak_deg - Math.min(x.start_deg, x.end_deg), 0)]) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.append(td);
    }
    reps.append(tr);
  });
  norms.textContent = "Maximum flexion against normal: " +
    v.flexion_vs_normal.map((c) => `${fmt(c.percent_of_normal, 0)} % of ${fmt(c.normal_deg, 0)}° (${c.source})`).join("; ") + ".";
}
$("sv-close").onclick = () => { $("session-view").hidden = true; openId = null; go("#/records"); };
$("sv-save").onclick = async () => {
  if (openId === null) return;
  const notes = $("sv-notes").value;
  try {
    // The version this page loaded: if someone saved in between, the
    // server refuses and we show theirs instead of overwriting it.
    const s = await call("PUT", `/api/sessions/${openId}`, { notes, version: openVersion }, "sv-said");
    openVersion = s.version;
    say("sv-said", `Notes of session ${openId} saved.`);
  } catch (e) {
    if (e.status !== 409) return;
    const s = await getJson(`/api/sessions/${openId}`);
    openVersion = s.version;
    $("sv-notes").value = s.notes;
    say("sv-said", `Someone else changed session ${openId} meanwhile; their notes are shown now. Yours were: “${notes}”. Edit and save again.`, true);
  }
};
$("sv-validate").onclick = async () => {
  if (openId === null) return;
  const id = openId;
  try {
    await post(`/api/sessions/${id}/validate`, {}, "sv-validation");
  } catch (e) {
    // A refusal says why (no trusted samples, streams not aligned): next
    // to the results it is about, not a score of zero.
    await openSession(id);
    $("sv-validation").textContent = `Not scored: ${e.message}`;
    return;
  }
  await openSession(id);
  loadSessions();
};

async function loadProgress() {
  const pid = $("patient").value;
  $("progress-view").hidden = !pid;
  if (!pid) return;
  const v = await getJson(`/api/patients/${pid}/progress`);
  const p = patients.find((x) => String(x.id) === pid);
  $("pv-name").textContent = p ? p.name : `patient ${pid}`;
  $("pv-report").href = `report.html?patient=${pid}`;
  showSides(pid);
  const best = Math.max(1, ...v.items.map((x) => (x.range_of_motion ? x.range_of_motion.rom_deg : 0)));
  const rows = v.items.map((x) => {
    const r = x.range_of_motion;
    // The width through the CSSOM: the page's Content-Security-Policy
    // allows no inline style attributes.
    const bar = r ? h("span", { class: "bar" }) : null;
    if (bar) bar.style.width = `${(100 * r.rom_deg) / best}%`;
    return h("tr", {}, h("td", {}, x.session_id), h("td", {}, localTime(x.started_at, false)),
      h("td", {}, `${x.configuration} ${x.inclination_deg}°`), h("td", {}, r ? `${fmt(r.min_deg, 0)}°` : "–"),
      h("td", {}, r ? `${fmt(r.max_deg, 0)}°` : "–"), h("td", { class: "rom-cell" }, r ? `${fmt(r.rom_deg, 0)}°` : "–", " ", bar));
  });
  fill($("progress"), rows.length ? rows : emptyRow(6, "No sessions yet."));
}

/// Left against right: each side's latest assessed flexion–extension, and
/// the asymmetry (from the patient's report, the server's figures).
async function showSides(pid) {
  const out = $("pv-sides");
  const r = await getJson(`/api/patients/${pid}/report`).catch(() => null);
  if (!r) { out.textContent = ""; return; }
  const latest = (side) => [...r.sessions].reverse().find((s) => s.side === side && s.assessment && s.movement === "flexion_extension");
  const part = (side) => {
    const s = latest(side);
    return s ? `${side} ${fmt(s.assessment.max_flexion_deg, 0)}° (arc ${fmt(s.assessment.arc_deg, 0)}°, ${localTime(s.started_at, false)})` : `${side} not assessed yet`;
  };
  const y = r.asymmetry;
  out.textContent = `Left and right, maximum flexion: ${part("left")} · ${part("right")}` +
    (y ? ` · asymmetry ${fmt(y.max_flexion_percent, 0)} % in flexion, ${fmt(y.arc_percent, 0)} % in arc.` : ".");
}

// ---- account, tokens, administration ----------------------------------

const day = (unix) => (unix ? new Date(unix * 1000).toISOString().slice(0, 10) : "never");
async function loadTokens() {
  const v = await getJson("/api/tokens");
  const rows = v.items.map((t) => h("tr", {}, h("td", {}, t.name), h("td", {}, t.created_at.slice(0, 10)), h("td", {}, day(t.expires_at)),
    h("td", {}, (t.last_used_at || "–").slice(0, 16).replace("T", " ")), h("td", {}, h("button", { dataset: { revoke: t.id } }, "Revoke"))));
  fill($("tokens"), rows.length ? rows : emptyRow(5, "No tokens."));
}
$("btn-token").onclick = async () => {
  const name = $("token-name").value.trim();
  if (!name) { say("token-said", "Give the token a name (what it is for) first.", true); return; }
  const t = await post("/api/tokens", { name }, "token-said");
  say("token-said", `Token “${name}” created.`);
  $("token-secret").textContent = t.token;
  $("token-new").hidden = false;
  $("token-name").value = "";
  loadTokens();
};
$("tokens").onclick = async (e) => {
  if (!e.target.dataset.revoke) return;
  await call("DELETE", `/api/tokens/${e.target.dataset.revoke}`);
  loadTokens();
};
$("btn-password").onclick = async () => {
  await call("PUT", "/api/me/password", { current: $("pw-current").value, new: $("pw-new").value }, "pw-said");
  $("pw-current").value = $("pw-new").value = "";
  say("pw-said", "Password changed; your other logins have ended.");
};

async function loadUsers() {
  const v = await getJson("/api/users");
  fill($("users"), v.items.map((u) => h("tr", {}, h("td", {}, u.username), h("td", {}, u.role), h("td", {}, u.disabled ? "disabled" : "active"),
    h("td", {}, u.created_at.slice(0, 10)),
    h("td", {}, h("button", { dataset: { user: u.id, disable: !u.disabled } }, u.disabled ? "Enable" : "Disable"), " ",
      h("button", { dataset: { unlock: u.id }, title: "Let every computer that had to wait after wrong passwords try this account again now" }, "Unlock")))));
}
$("users").onclick = async (e) => {
  const unlock = e.target.dataset.unlock;
  if (unlock) {
    const v = await post(`/api/users/${unlock}/unlock`, {}, "nu-said");
    say("nu-said", v.addresses ? `Unlocked: ${v.addresses} computer(s) may try again now.` : "Nothing was waiting for this account.");
    return;
  }
  const id = e.target.dataset.user;
  if (!id) return;
  await call("PUT", `/api/users/${id}`, { disabled: e.target.dataset.disable === "true" }, "nu-said");
  loadUsers();
};
$("btn-add-user").onclick = async () => {
  const u = await post("/api/users", { username: $("nu-name").value.trim(), password: $("nu-password").value, role: $("nu-role").value }, "nu-said");
  $("nu-name").value = $("nu-password").value = "";
  say("nu-said", `Account ${u.username} (${u.role}) created.`);
  loadUsers();
};
async function loadAudit() {
  const pid = $("audit-patient").value.trim();
  if (pid && !/^\d+$/.test(pid)) { say("audit-said", "A patient id is a number (see the sessions list).", true); return; }
  const v = await call("GET", `/api/audit?limit=100${pid ? `&patient_id=${pid}` : ""}`, undefined, "audit-said");
  say("audit-said", "");
  fill($("audit"), v.items.map((a) => h("tr", {},
    [localTime(a.at), a.username, a.action, a.patient_id ?? "–", a.session_id ?? "–", a.detail].map((c) => h("td", {}, c)))));
}
$("btn-audit").onclick = loadAudit;

// ---- login -------------------------------------------------------------

let me = null, setupNeeded = false;
// The view is shown from the first moment; what the address asks for
// (a session, a patient) once logged in and the patients are known.
let route = { view: "live" };
startRouter((r) => { route = r; if (me) onRoute(r); requestAnimationFrame(resizePlots); });
labelTableCells();
async function showGate(why) {
  me = null;
  if (socket) { const ws = socket; socket = null; ws.close(); }
  $("btn-logout").hidden = true;
  $("who").textContent = "";
  const st = await fetch("/api/setup").then((r) => r.json()).catch(() => ({}));
  setupNeeded = !!st.needed;
  const fromUrl = new URLSearchParams(location.hash.slice(1)).get("setup");
  $("gate-title").textContent = setupNeeded ? "Set up Gonio" : "Log in to Gonio";
  $("gate-intro").textContent = setupNeeded
    ? "No account exists yet. Create the first (admin) account with the one-time secret printed on the server's console."
    : why || "Health data: log in with your own account.";
  $("gate-token-row").hidden = !setupNeeded;
  if (fromUrl && setupNeeded) $("gate-token").value = fromUrl;
  $("gate-password").autocomplete = setupNeeded ? "new-password" : "current-password";
  $("gate-submit").textContent = setupNeeded ? "Create the admin account" : "Log in";
  $("gate-error").textContent = "";
  document.querySelector("main").inert = true;
  $("gate").hidden = false;
  $("gate-user").focus();
}
$("gate-form").onsubmit = async (e) => {
  e.preventDefault();
  const body = { username: $("gate-user").value.trim(), password: $("gate-password").value };
  if (setupNeeded) body.token = $("gate-token").value.trim();
  const r = await fetch(setupNeeded ? "/api/setup" : "/api/login", {
    method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body),
  });
  const v = await r.json().catch(() => ({}));
  if (!r.ok) { $("gate-error").textContent = v.error || `error ${r.status}`; return; }
  $("gate-password").value = "";
  if (setupNeeded) history.replaceState(null, "", location.pathname);
  start(v.user);
};
$("btn-logout").onclick = async () => {
  await post("/api/logout").catch(() => {});
  showGate("Logged out.");
};

async function start(user) {
  me = user;
  $("gate").hidden = true;
  document.querySelector("main").inert = false;
  $("who").textContent = `${user.username} (${user.role})`;
  $("btn-logout").hidden = false;
  $("admin-view").hidden = user.role !== "admin";
  // The flag bits and stream names, before any live message is read.
  try {
    await loadDefinitions(getJson);
  } catch (e) {
    showMessage(`The server's definitions could not be loaded (${e.message}): reload the page.`, true);
    return;
  }
  // A reload mid-session: the server has kept recording; show where it is.
  getJson("/api/acquisition").then((a) => { if (a && a.devices) showStatus(a); }).catch(() => {});
  if (!socket) connect();
  loadPatients().then(() => {
    const kept = sessionStorage.getItem("gonio.patient");
    if (kept && patients.some((p) => String(p.id) === kept)) $("patient").value = kept;
    loadSessions();
    loadProgress();
    onRoute(route);
  }).catch(() => {});
  loadTokens().catch(() => {});
  if (user.role === "admin") { loadUsers().catch(() => {}); loadAudit().catch(() => {}); }
}

fetch("/api/me").then(async (r) => (r.ok ? start((await r.json()).user) : showGate())).catch(() => showGate());
