// The printable report of a session (`report.html?session=ID`) or of a
// patient's progress (`report.html?patient=ID`). It renders the server's
// report JSON (`/api/sessions/{id}/report`, `/api/patients/{id}/report`)
// and nothing else, so the paper and the records system get the same
// figures. The PDF is the browser's: "Print or save as PDF" prints this page
// through report.css's print rules (A4), which keeps the patient's name in
// any script the browser can show, the plot as crisp vectors, and needs no
// fonts or PDF library on the server.
//
// The DOM is built with textContent only: nothing from the server is
// parsed as HTML.

import { assessmentSummary, assessmentTurns, exerciseCounts, extensionText, fmt as fmtDecimals, isPronation, localTime, measured, movementName, pronationFigures, TIME_ZONE as ZONE } from "./words.js";
import { h as el } from "./dom.js";

const params = new URLSearchParams(location.search);
const SVG_NS = "http://www.w3.org/2000/svg";

function svg(tag, attrs = {}, ...children) {
  const e = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  for (const c of children) e.append(typeof c === "string" ? document.createTextNode(c) : c);
  return e;
}

/// Whole degrees unless said otherwise.
const fmt = (v, d = 0) => fmtDecimals(v, d);

const local = (iso, time = true) => localTime(iso, time, "long");

async function getJson(path) {
  const r = await fetch(path);
  if (r.status === 401) throw new Error("Log in to the dashboard first, then open the report again.");
  const v = await r.json().catch(() => ({}));
  if (!r.ok) throw new Error(v.error || `the server answered ${r.status}`);
  return v;
}

/// Numbered sources, in the order first cited.
class Sources {
  constructor() { this.list = []; }
  cite(source) {
    let i = this.list.indexOf(source);
    if (i < 0) i = this.list.push(source) - 1;
    return `[${i + 1}]`;
  }
  section() {
    if (!this.list.length) return null;
    return el("section", {}, el("h2", {}, "Sources of the normal values"),
      el("ol", { class: "sources" }, this.list.map((s) => el("li", {}, s))));
  }
}

function patientBlock(p, age) {
  if (!p) return el("section", {}, el("h2", {}, "Patient"), el("p", { class: "sub" }, "No patient was chosen for this session."));
  const born = p.date_of_birth ? `${local(p.date_of_birth, false)}` + (age !== null && age !== undefined ? ` (${age} years)` : "") : "not recorded";
  const rows = [
    ["Name", p.name], ["Record number", p.code || "not recorded"], ["Date of birth", born],
    ["Sex", p.sex === "unspecified" ? "not recorded" : p.sex], ["Affected side", p.affected_side],
    ["Diagnosis", p.diagnosis || "not recorded"],
  ];
  return el("section", { id: "r-patient" }, el("h2", {}, "Patient"),
    el("dl", {}, rows.map(([k, v]) => [el("dt", {}, k), el("dd", {}, v)])));
}

function figuresTable(a, sources) {
  const body = el("tbody", {});
  const pct = (c) => el("td", { class: `num${c.percent_of_normal < 90 ? " low" : ""}` }, `${fmt(c.percent_of_normal)} %`);
  if (isPronation(a)) {
    for (const [name, measured, list] of pronationFigures(a)) {
      list.forEach((c, i) => body.append(el("tr", {},
        el("td", {}, i === 0 ? name : ""), el("td", { class: "num" }, i === 0 ? `${fmt(measured)}°` : ""),
        el("td", { class: "num" }, `${fmt(c.normal_deg)}° ${sources.cite(c.source)}`), pct(c))));
    }
    return el("table", { id: "r-figures" },
      el("thead", {}, el("tr", {}, el("th", {}, "Figure"), el("th", { class: "num" }, "Measured"),
        el("th", { class: "num" }, "Normal"), el("th", { class: "num" }, "% of normal"))), body);
  }
  a.flexion_vs_normal.forEach((c, i) => body.append(el("tr", {},
    el("td", {}, i === 0 ? "Maximum flexion" : ""), el("td", { class: "num" }, i === 0 ? `${fmt(a.max_flexion_deg)}°` : ""),
    el("td", { class: "num" }, `${fmt(c.normal_deg)}° ${sources.cite(c.source)}`), pct(c))));
  body.append(el("tr", {}, el("td", {}, "Extension"), el("td", { class: "num" }, extensionText(a)),
    el("td", { class: "num" }, `${fmt(a.extension_norm.degrees)}° ${sources.cite(a.extension_norm.source)}`), el("td", { class: "num" }, "–")));
  a.arc_vs_normal.forEach((c, i) => body.append(el("tr", {},
    el("td", {}, i === 0 ? "Arc (extension to flexion)" : ""), el("td", { class: "num" }, i === 0 ? `${fmt(a.arc_deg)}°` : ""),
    el("td", { class: "num" }, `${fmt(c.normal_deg)}° ${sources.cite(c.source)}`), pct(c))));
  return el("table", { id: "r-figures" },
    el("thead", {}, el("tr", {}, el("th", {}, "Figure"), el("th", { class: "num" }, "Measured"),
      el("th", { class: "num" }, "Normal"), el("th", { class: "num" }, "% of normal"))), body);
}

function repetitionsTable(a) {
  const pron = isPronation(a);
  return el("table", { id: "r-reps" },
    el("thead", {}, el("tr", {}, [pron ? "Turn" : "Repetition", "Start", "Peak", "Return", "Arc"].map((h, i) => el("th", { class: i ? "num" : null }, h)))),
    el("tbody", {}, assessmentTurns(a).map(([kind, r], i) => el("tr", {},
      el("td", {}, pron ? `${i + 1} (${kind})` : String(i + 1)),
      [r.start_deg, r.peak_deg, r.end_deg, r.peak_deg - Math.min(r.start_deg, r.end_deg)].map((v) => el("td", { class: "num" }, `${fmt(v)}°`))))));
}

/// Lines on shared axes: `series` = [{t:[], y:[], color, dots, gap}], a
/// line broken where consecutive samples are more than `gap` apart (no line
/// drawn across what was not recorded or not trusted). `ticks`: the x
/// values to label (default: seven, evenly spaced).
function linePlot(series, { width = 720, height = 240, xLabel = (v) => `${fmt(v)} s`, ticks = null, pad = 0, label }) {
  const m = { l: 44, r: 10, t: 10, b: 24 };
  const xs = series.flatMap((s) => s.t), ys = series.flatMap((s) => s.y).filter(Number.isFinite);
  if (!xs.length || !ys.length) return el("p", { class: "sub" }, "No angle was recorded.");
  let [x0, x1] = [Math.min(...xs) - pad, Math.max(...xs) + pad];
  let [y0, y1] = [Math.min(0, ...ys), Math.max(...ys)];
  if (x1 === x0) x1 = x0 + 1;
  y0 = Math.floor(y0 / 30) * 30; y1 = Math.max(y0 + 30, Math.ceil(y1 / 30) * 30);
  const X = (v) => m.l + (v - x0) / (x1 - x0) * (width - m.l - m.r);
  const Y = (v) => height - m.b - (v - y0) / (y1 - y0) * (height - m.t - m.b);
  const root = svg("svg", { viewBox: `0 0 ${width} ${height}`, role: "img", "aria-label": label });
  for (let v = y0; v <= y1; v += 30) {
    root.append(svg("line", { x1: m.l, x2: width - m.r, y1: Y(v), y2: Y(v), stroke: "#e5e7eb" }),
      svg("text", { x: m.l - 4, y: Y(v) + 4, "text-anchor": "end" }, `${v}°`));
  }
  for (const v of ticks || [0, 1, 2, 3, 4, 5, 6].map((k) => x0 + (x1 - x0) * k / 6)) {
    root.append(svg("text", { x: X(v), y: height - 6, "text-anchor": "middle" }, xLabel(v)));
  }
  for (const s of series) {
    let run = [];
    const flush = () => {
      if (run.length > 1) root.append(svg("polyline", { points: run.join(" "), fill: "none", stroke: s.color, "stroke-width": s.width || 1.4 }));
      run = [];
    };
    s.t.forEach((t, i) => {
      if (!Number.isFinite(s.y[i])) { flush(); return; }
      if (i > 0 && s.gap && t - s.t[i - 1] > s.gap) flush();
      const [cx, cy] = [X(t).toFixed(1), Y(s.y[i]).toFixed(1)];
      run.push(`${cx},${cy}`);
      if (s.dots) root.append(svg("circle", { cx, cy, r: 3.5, fill: s.color }));
    });
    flush();
  }
  return root;
}

function validationTable(v) {
  if (!v.length) return el("p", { class: "sub" }, "Not validated against an encoder.");
  return el("table", { id: "r-validation" },
    el("thead", {}, el("tr", {}, ["Algorithm / method", "RMSE", "Mean error", "Max error", "Correlation"].map((h, i) => el("th", { class: i ? "num" : null }, h)))),
    el("tbody", {}, v.map((x) => el("tr", {}, el("td", {}, `${x.algorithm} / ${x.method}`),
      el("td", { class: "num" }, `${fmt(x.rmse_deg, 2)}°`), el("td", { class: "num" }, `${fmt(x.mean_error_deg, 2)}°`),
      el("td", { class: "num" }, `${fmt(x.max_error_deg, 2)}°`), el("td", { class: "num" }, fmt(x.correlation, 3))))));
}

function signature(therapist) {
  return el("div", { class: "signature" },
    el("div", {}, `Therapist: ${therapist || ""}`), el("div", {}, "Signature and date"));
}

function header(title, sub) {
  return [el("h1", {}, title), el("p", { class: "sub" }, sub)];
}

async function sessionReport(id) {
  const [r, sum] = await Promise.all([getJson(`/api/sessions/${id}/report`), getJson(`/api/sessions/${id}/summary?points=800`)]);
  const s = r.session, sources = new Sources();
  const side = measured(s);
  const what = s.movement === "pronation_supination" ? "Forearm rotation" : "Elbow range of motion";
  const parts = header(`${what} — session report`,
    `Session ${s.id} · ${local(s.started_at)} (${ZONE}) · ${side} · ${movementName(s.movement)}`);
  parts.push(patientBlock(r.patient, s.age_years));
  const rom = s.range_of_motion;
  parts.push(el("section", { id: "r-session" }, el("h2", {}, "Session"), el("dl", {},
    [["Date and time", `${local(s.started_at)} (${ZONE})`], ["Side measured", s.side || "not recorded"],
      ["Movement", movementName(s.movement)],
      ["Protocol", { "assessment-active": "guided assessment, active range", "assessment-passive": "guided assessment, passive range" }[s.protocol] || s.protocol],
      ["Therapist", s.therapist || "not recorded"],
      ["Set-up", `${s.configuration}, ${s.algorithm} / ${s.method}`],
      ["Range over trusted angles", rom ? `${fmt(rom.min_deg)}° to ${fmt(rom.max_deg)}° (${fmt(rom.rom_deg)}°)` : "none trusted"],
      ["Notes", s.notes || "–"]].map(([k, v]) => [el("dt", {}, k), el("dd", {}, v)]))));
  const a = s.assessment;
  const assessed = el("section", { id: "r-assessment" }, el("h2", {}, "Assessment"));
  if (a) {
    assessed.append(el("p", { id: "r-summary" }, assessmentSummary(a) +
      (a.untrusted_share > 0.005 ? ` · ${fmt(100 * a.untrusted_share)} % of the recording untrusted, not counted` : "")));
    assessed.append(figuresTable(a, sources), repetitionsTable(a));
  } else {
    assessed.append(el("p", { id: "r-summary", class: "error" }, `Not assessed: ${s.not_assessed}.`));
  }
  parts.push(assessed);
  if (s.exercise) {
    const t = s.exercise.target;
    parts.push(el("section", { id: "r-exercise" }, el("h2", {}, "Exercise"),
      el("p", {}, `Target ${fmt(t.target_deg)}° (counted from ${fmt(t.target_deg - t.band_deg)}°), held ${t.hold_s} s: ${exerciseCounts(s.exercise)}.`)));
  }
  // Seconds from the session's first sample; the untrusted angle in grey
  // under the trusted one, which alone counts.
  const t0 = Math.min(...[sum.joint.t[0], sum.encoder.t[0]].filter(Number.isFinite), Infinity);
  const shift = (xs) => xs.map((t) => t - (Number.isFinite(t0) ? t0 : 0));
  const gap = 1.0;
  parts.push(el("section", { class: "keep" }, el("h2", {}, "Angle over the session"),
    el("p", { class: "legend sub" }, el("span", { class: "angle" }, "joint angle (trusted)"), el("span", { class: "untrusted" }, "not trusted"),
      sum.encoder.t.length ? el("span", { class: "encoder" }, "encoder") : null),
    linePlot([{ t: shift(sum.joint.t), y: sum.joint.deg, color: "#c4c4c8", gap, width: 1.2 },
      { t: shift(sum.encoder.t), y: sum.encoder.deg, color: "#e11d48", gap },
      { t: shift(sum.trusted.t), y: sum.trusted.deg, color: "#0b63c5", gap, width: 1.6 }],
    { label: "The session's joint angle (and encoder) against seconds from the start" })));
  parts.push(el("section", { class: "keep" }, el("h2", {}, "Validation against the encoder"), validationTable(s.validation)));
  parts.push(sources.section(), signature(s.therapist), footer(r));
  document.title = `Gonio report — session ${s.id}${r.patient ? ` — ${r.patient.name}` : ""}`;
  return parts;
}

async function patientReport(id) {
  const r = await getJson(`/api/patients/${id}/report`);
  const sources = new Sources();
  const parts = header("Elbow range of motion — progress report", `${r.patient.name} · ${r.sessions.length} session(s)`);
  parts.push(patientBlock(r.patient, r.sessions.length ? r.sessions[r.sessions.length - 1].age_years : null));
  // The chart follows flexion; the table lists every session.
  const assessed = r.sessions.filter((s) => s.assessment && !isPronation(s.assessment));
  const chart = el("section", { id: "r-progress", class: "keep" }, el("h2", {}, "Progress"));
  if (assessed.length) {
    // One column per assessed session, oldest left, labelled with its
    // date and side; each side its own line.
    const idx = assessed.map((_, i) => i);
    const label = (i) => `${local(assessed[i].started_at, false)}${assessed[i].side ? ` · ${assessed[i].side[0].toUpperCase()}` : ""}`;
    const bySide = (side, pick) => ({ t: idx.filter((i) => (assessed[i].side || "") === side), y: idx.filter((i) => (assessed[i].side || "") === side).map((i) => pick(assessed[i].assessment)) });
    const series = [];
    for (const [side, shade] of [["left", ["#0b63c5", "#e11d48"]], ["right", ["#0f766e", "#b45309"]], ["", ["#6b7280", "#9ca3af"]]]) {
      const f = bySide(side, (a) => a.max_flexion_deg), e = bySide(side, (a) => a.extension_deg);
      if (f.t.length) series.push({ ...f, color: shade[0], dots: true }, { ...e, color: shade[1], dots: true });
    }
    chart.append(el("p", { class: "legend sub" }, "Maximum flexion (upper points) and extension (lower) per assessed session; " +
      "left side blue and red, right side green and amber."),
    linePlot(series, { height: 220, pad: 0.5, ticks: idx, xLabel: (v) => label(v), label: "Maximum flexion and extension per assessed session" }));
  } else {
    chart.append(el("p", { class: "sub" }, "No session could be assessed yet."));
  }
  parts.push(chart);
  const row = (s) => {
    const a = s.assessment, rot = a && isPronation(a), pct = a && (rot ? a.pronation_vs_normal[0] : a.flexion_vs_normal[0]);
    return el("tr", {}, el("td", {}, `${local(s.started_at)}`), el("td", {}, s.side || "–"), el("td", {}, movementName(s.movement)),
      el("td", { class: "num" }, a ? (rot ? `pronation ${fmt(a.max_pronation_deg)}°` : `${fmt(a.max_flexion_deg)}°`) : "–"),
      el("td", { class: "num" }, a ? (rot ? `supination ${fmt(a.max_supination_deg)}°` : extensionText(a)) : "–"),
      el("td", { class: "num" }, a ? `${fmt(a.arc_deg)}°` : "–"),
      el("td", { class: "num" }, pct ? `${fmt(pct.percent_of_normal)} % ${sources.cite(pct.source)}` : (s.not_assessed ? "not assessed" : "–")));
  };
  parts.push(el("section", {}, el("h2", {}, `Sessions (times in ${ZONE})`), el("table", { id: "r-sessions" },
    el("thead", {}, el("tr", {}, ["Date", "Side", "Movement", "Max flexion (pronation)", "Extension (supination)", "Arc", "Flexion (pronation), % of normal"].map((h, i) => el("th", { class: i > 2 ? "num" : null }, h)))),
    el("tbody", {}, r.sessions.map(row)))));
  const y = r.asymmetry;
  parts.push(el("section", { id: "r-asymmetry" }, el("h2", {}, "Left and right"),
    el("p", {}, y ? `Maximum flexion differs by ${fmt(y.max_flexion_percent)} % and the arc by ${fmt(y.arc_percent)} % between the latest left (session ${y.left_session_id}) and right (session ${y.right_session_id}) assessments.`
      : "Both sides need an assessed flexion–extension session for a comparison."),
    r.pronation_asymmetry ? el("p", { id: "r-rotation-asymmetry" }, `Maximum pronation differs by ${fmt(r.pronation_asymmetry.max_pronation_percent)} %, supination by ${fmt(r.pronation_asymmetry.max_supination_percent)} % and the arc by ${fmt(r.pronation_asymmetry.arc_percent)} % between the latest left (session ${r.pronation_asymmetry.left_session_id}) and right (session ${r.pronation_asymmetry.right_session_id}) pronation–supination assessments.`) : null));
  const last = r.sessions[r.sessions.length - 1];
  parts.push(sources.section(), signature(last ? last.therapist : ""), footer(r));
  document.title = `Gonio progress report — ${r.patient.name}`;
  return parts;
}

function footer(r) {
  return el("p", { class: "sub" }, `Generated ${local(r.generated_at)} (${ZONE}) by Gonio. Angles are measured by inertial sensors; ` +
    "only values the method trusted count in the figures.");
}

async function main() {
  const out = document.getElementById("report");
  const session = params.get("session"), patient = params.get("patient");
  const valid = (v) => v !== null && /^\d+$/.test(v);
  try {
    if (!valid(session) && !valid(patient)) throw new Error("open a report from the dashboard (the address needs ?session=ID or ?patient=ID)");
    const parts = valid(session) ? await sessionReport(session) : await patientReport(patient);
    out.replaceChildren(...parts.filter(Boolean));
    document.getElementById("json-link").href = valid(session) ? `/api/sessions/${session}/report` : `/api/patients/${patient}/report`;
    const print = document.getElementById("btn-print");
    print.disabled = false;
    print.onclick = () => window.print();
    document.body.dataset.ready = "true";
  } catch (e) {
    out.replaceChildren(el("p", { class: "error", role: "alert" }, `The report could not be made: ${e.message}`));
    document.body.dataset.ready = "error";
  }
}

main();
