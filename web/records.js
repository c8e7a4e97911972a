// Patients, sessions and progress: the patient chosen for the recording
// (and its record), the sessions list, a session's page (plot, notes,
// exports, validation, assessment) at `#/sessions/ID`, and the chosen
// patient's range of motion across sessions with left against right.
import { $, emptyRow, fill, h } from "./dom.js";
import { call, getJson, post, say } from "./api.js";
import { defs, fillOptions } from "./definitions.js";
import { assessmentSummary, assessmentTurns, exerciseCounts, fmt, isPronation, label, localTime, measured, movementName, pronationFigures, TIME_ZONE } from "./words.js";
import { go } from "./views.js";
import { plotSize, secondsAxis } from "./plots.js";

// ---- patients ------------------------------------------------------------

let patients = [];
/// The patients' list, for the patient menu.
export async function loadPatients() {
  const v = await getJson("/api/patients?limit=500");
  patients = v.items;
  const keep = $("patient").value;
  fill($("patient"), h("option", { value: "" }, "— none —"), patients.map((p) => h("option", { value: String(p.id) }, p.name)));
  $("patient").value = keep;
}

/// Chooses a patient, as if from the menu (when it is in the list).
export function choosePatient(id) {
  if (!id || String(id) === $("patient").value || !patients.some((p) => String(p.id) === String(id))) return;
  $("patient").value = String(id);
  $("patient").onchange();
}

/// The menus of the patient's and the session's fields, from the server's
/// vocabularies.
export function fillPatientOptions() {
  fillOptions($("np-sex"), defs.sexes, (v) => label("sexes", v));
  for (const id of ["np-side", "side", "ga-side"]) fillOptions($(id), defs.sides, (v) => label("sides", v));
  fillOptions($("movement"), defs.movements, (v) => label("movements", v));
  // The guided assessment finds flexion–extension repetitions only.
  fillOptions($("ga-movement"), defs.movements, (v) => label("movements", v));
}

$("btn-add-patient").onclick = async () => {
  const name = $("new-patient").value.trim();
  if (!name) { say("patient-error", "Type a name or a pseudonymous code first.", true); return; }
  const same = patients.find((p) => p.name.trim().toLowerCase() === name.toLowerCase());
  if (same && !confirm(`A patient named “${same.name}” is already recorded${same.code ? ` (MRN ${same.code})` : ""}. Add another patient of the same name?`)) {
    say("patient-error", `Not added: “${same.name}” exists; choose it in the list.`, true);
    return;
  }
  const body = { name, sex: $("np-sex").value, side: $("np-side").value };
  for (const [field, id] of [["code", "np-code"], ["date_of_birth", "np-dob"], ["diagnosis", "np-diagnosis"]]) {
    const v = $(id).value.trim();
    if (v) body[field] = v;
  }
  say("patient-error", "");
  let p;
  try {
    p = await post("/api/patients", body, "patient-error");
  } catch (e) {
    if (e.status) say("patient-error", `The patient was not added: ${e.message}.`, true);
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

/// After a reload mid-recording: the page shows the patient being recorded
/// (once per session, and only when none is chosen).
let adopted = null;
export async function adoptRecordingPatient(sessionId) {
  if (adopted === sessionId || $("patient").value || !patients.length) return;
  adopted = sessionId;
  const s = await getJson(`/api/sessions/${sessionId}`);
  if (s.patient_id && !$("patient").value) {
    $("patient").value = String(s.patient_id);
    $("patient").dispatchEvent(new Event("change"));
  }
}

// ---- sessions --------------------------------------------------------------

/// The sessions list (of the chosen patient, or of all).
export async function loadSessions() {
  const pid = $("patient").value;
  const v = await getJson(`/api/sessions?limit=50${pid ? `&patient_id=${pid}` : ""}`);
  const names = Object.fromEntries(patients.map((p) => [p.id, p.name]));
  $("sessions-filter").textContent = pid ? `of ${names[pid] || "this patient"}` : "(all patients)";
  const rows = v.items.map((s) => {
    const sess = s.validation[0];
    return h("tr", {}, h("td", {}, s.id), h("td", {}, names[s.patient_id] || "–"), h("td", {}, localTime(s.started_at)),
      h("td", {}, s.status), h("td", {}, `${s.station ? `${s.station} · ` : ""}${s.configuration} ${s.inclination_deg}° · ${s.method}`),
      h("td", {}, s.range_of_motion ? `${fmt(s.range_of_motion.rom_deg, 0)}°` : "–"), h("td", {}, sess ? `${fmt(sess.rmse_deg, 2)}°` : "–"),
      h("td", {}, h("button", { dataset: { open: s.id } }, "View")));
  });
  fill($("sessions"), rows.length ? rows : emptyRow(8, "No sessions yet."));
}
$("sessions").onclick = (e) => { if (e.target.dataset.open) showSession(Number(e.target.dataset.open)); };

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
export function showSession(id) {
  if (location.hash === `#/sessions/${id}`) openSession(id);
  else go(`#/sessions/${id}`);
}

/// What a records address asks for beyond its view (see web/views.js).
export function onRecordsRoute(route) {
  if (route.session && route.session !== openId) openSession(route.session).catch(() => {});
  if (route.patient) choosePatient(route.patient);
}

/// The session plot to its box's size.
export function resizeSessionPlot() {
  const el = $("plot-session");
  if (sessionPlot && el.offsetParent !== null) sessionPlot.setSize(plotSize(el));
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
  $("sv-info").textContent = `${localTime(s.started_at)} (${TIME_ZONE})${s.station ? ` at ${s.station}` : ""} · ${measured(s)}, ${movement} · ` +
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
  $("sv-validation").textContent = validationFound(res.items || []);
  showAssessment(id);
  const el = $("plot-session");
  if (sessionPlot) sessionPlot.destroy();
  const degrees = (u, v) => (v == null ? "–" : `${fmt(v)}°`);
  sessionPlot = new uPlot({
    ...plotSize(el),
    // At least −10° to 40° shown: a session at rest is a flat line, not
    // its noise magnified to fill the plot.
    scales: { x: { time: false }, y: { range: (u, lo, hi) => [Math.min(lo ?? 0, -10), Math.max(hi ?? 0, 40)] } },
    axes: [{ values: secondsAxis() }, { values: (u, ticks) => ticks.map((v) => `${v}°`), size: 56 }],
    series: [{ label: "time", value: (u, v) => (v == null ? "–" : `${v.toFixed(2)} s`) },
      { label: "angle", stroke: "#0b63c5", width: 1.5, spanGaps: true, value: degrees },
      { label: "encoder", stroke: "#e11d48", width: 1.5, spanGaps: true, value: degrees }],
  }, join(sum.joint, sum.encoder), el);
  $("session-view").scrollIntoView({ behavior: "smooth", block: "start" });
}

/// What the validation found besides the figures: how many trusted samples
/// it scored and how far apart the encoder and the angle were.
function validationFound(items) {
  const whole = items.find((x) => x.segment === "session");
  if (!whole) return "";
  try {
    const d = JSON.parse(whole.details);
    return `Scored ${d.samples ?? "?"} trusted samples` +
      (d.untrusted_fraction !== undefined ? ` (${fmt(100 * d.untrusted_fraction, 0)} % of the movement untrusted, left out)` : "") +
      (d.encoder_lag_s !== undefined ? `; encoder ${fmt(1000 * d.encoder_lag_s, 1)} ms from the angle` : "") + ".";
  } catch { return ""; }
}

/// A stored exercise in one line (its counts exist once it was stopped).
function exerciseText(x) {
  const t = x.target;
  return `Exercise: reach ${t.target_deg}° (within ${t.band_deg}°), hold ${t.hold_s} s: ${exerciseCounts(x)}.`;
}

// The session's assessment: repetitions found by the server, the figures a
// therapist reports, each against the norms with their sources.
async function showAssessment(id) {
  const out = $("sv-assessment"), norms = $("sv-norms");
  $("sv-reps").replaceChildren();
  norms.textContent = "";
  const r = await fetch(`/api/sessions/${id}/assessment`);
  const v = await r.json().catch(() => ({}));
  if (!r.ok) {
    out.textContent = r.status === 422 ? `Nothing to assess: ${v.error}.` : `The assessment could not be loaded (${v.error || r.status}).`;
    return;
  }
  out.textContent = assessmentSummary(v) +
    (v.untrusted_share > 0 ? ` · ${fmt(100 * v.untrusted_share, 0)} % of the session untrusted, not counted` : "");
  const pron = isPronation(v);
  fill($("sv-reps"), assessmentTurns(v).map(([kind, x], i) => h("tr", {},
    [pron ? `${i + 1} (${kind})` : i + 1, fmt(x.start_deg, 0), fmt(x.peak_deg, 0), fmt(x.end_deg, 0), fmt(x.peak_deg - Math.min(x.start_deg, x.end_deg), 0)].map((c) => h("td", {}, c)))));
  const against = (list) => list.map((c) => `${fmt(c.percent_of_normal, 0)} % of ${fmt(c.normal_deg, 0)}° (${c.source})`).join("; ");
  norms.textContent = pron
    ? pronationFigures(v).map(([name, , list]) => `${name} against normal: ${against(list)}.`).join(" ")
    : `Maximum flexion against normal: ${against(v.flexion_vs_normal)}.`;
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

// ---- progress ----------------------------------------------------------

/// The chosen patient's range of motion across sessions.
export async function loadProgress() {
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
    // Forearm rotation's range runs from supination (negative) to
    // pronation: said so in the extension and flexion columns.
    const rot = x.movement === "pronation_supination";
    const low = r ? (rot ? `supination ${fmt(-r.min_deg, 0)}°` : `${fmt(r.min_deg, 0)}°`) : "–";
    const high = r ? (rot ? `pronation ${fmt(r.max_deg, 0)}°` : `${fmt(r.max_deg, 0)}°`) : "–";
    return h("tr", {}, h("td", {}, x.session_id), h("td", {}, localTime(x.started_at, false)),
      h("td", {}, `${x.configuration} ${x.inclination_deg}°`), h("td", {}, low),
      h("td", {}, high), h("td", { class: "rom-cell" }, r ? `${fmt(r.rom_deg, 0)}°` : "–", " ", bar));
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
  // Pronation–supination, once either side has been assessed in it.
  const rot = (side) => [...r.sessions].reverse().find((s) => s.side === side && s.assessment && s.movement === "pronation_supination");
  const turned = (side) => {
    const s = rot(side);
    return s ? `${side} pronation ${fmt(s.assessment.max_pronation_deg, 0)}°, supination ${fmt(s.assessment.max_supination_deg, 0)}° (${localTime(s.started_at, false)})` : `${side} not assessed yet`;
  };
  const z = r.pronation_asymmetry;
  $("pv-rotation").textContent = rot("left") || rot("right")
    ? `Left and right, forearm rotation: ${turned("left")} · ${turned("right")}` +
      (z ? ` · asymmetry ${fmt(z.max_pronation_percent, 0)} % in pronation, ${fmt(z.max_supination_percent, 0)} % in supination.` : ".")
    : "";
}
