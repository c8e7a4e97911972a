// Gonio dashboard: one WebSocket for everything live, fetch() for the
// buttons. Plots are drawn on canvases once per animation frame from
// columnar ring buffers, so they stay smooth at the full data rate.
"use strict";

const WINDOW_S = 20;
const $ = (id) => document.getElementById(id);

class Series {
  constructor(n) { this.t = []; this.v = Array.from({ length: n }, () => []); }
  push(t, values) {
    this.t.push(t);
    values.forEach((x, i) => this.v[i].push(x));
    const cut = this.t.findIndex((x) => x >= t - WINDOW_S);
    if (cut > 0) { this.t.splice(0, cut); this.v.forEach((c) => c.splice(0, cut)); }
  }
}

const angle = new Series(1), encoder = new Series(1), euler = new Series(3);
let rom = null, now = 0, dirty = false;

function draw(canvas, series, colors, range) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== w * dpr) { canvas.width = w * dpr; canvas.height = h * dpr; }
  const g = canvas.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, w, h);
  let [lo, hi] = range;
  const y = (v) => h - 4 - ((v - lo) / (hi - lo)) * (h - 8);
  const x = (t) => ((t - (now - WINDOW_S)) / WINDOW_S) * w;
  g.strokeStyle = "#eee"; g.fillStyle = "#999"; g.font = "12px system-ui";
  const step = hi - lo > 200 ? 90 : 30;
  for (let v = Math.ceil(lo / step) * step; v <= hi; v += step) {
    g.beginPath(); g.moveTo(0, y(v)); g.lineTo(w, y(v)); g.stroke(); g.fillText(v + "°", 4, y(v) - 2);
  }
  series.forEach((s, k) => s.v.forEach((col, i) => {
    g.strokeStyle = colors[k][i]; g.lineWidth = 2; g.beginPath();
    col.forEach((v, j) => { const px = x(s.t[j]), py = y(v); j ? g.lineTo(px, py) : g.moveTo(px, py); });
    g.stroke();
  }));
}

function frame() {
  if (dirty) {
    draw($("plot-angle"), [angle, encoder], [["#0b63c5"], ["#e11d48"]], [-20, 160]);
    draw($("plot-euler"), [euler], [["#0b63c5", "#16a34a", "#d97706"]], [-180, 180]);
    dirty = false;
  }
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);

function showStatus(s) {
  const rows = s.devices.map((d) => {
    const bad = !["streaming", "connected", "calibrating"].includes(d.state);
    const cal = d.gyro_calibration ? d.gyro_calibration.status : "–";
    const calBtn = d.kind === "imu" ? ` <button data-cal="${d.port}">Calibrate gyro</button>` : "";
    const hint = bad ? ` — ${d.last_error || ""}. Check the cable and the board's power; it reconnects by itself.` : "";
    return `<tr><td>${d.port}</td><td>${d.role || "–"}</td><td class="${bad ? "bad" : ""}">${d.state}${hint}</td>` +
      `<td>${d.rate_hz ? d.rate_hz.toFixed(1) + " Hz" : "–"}</td><td>${d.frame_errors}</td><td>${d.dropped_samples}</td><td>${cal}${calBtn}</td></tr>`;
  });
  $("devices").innerHTML = rows.join("");
  $("rec").hidden = !s.recording;
  $("btn-start").disabled = !!s.recording;
  $("btn-stop").disabled = !s.recording;
  $("method").textContent = s.method;
  if (document.activeElement !== $("algorithm")) $("algorithm").value = s.algorithm;
  if (document.activeElement !== $("joint-method")) $("joint-method").value = s.method;
  methodStatus = s.method_status || null;
}
let methodStatus = null;

// Why a value is provisional, and what to do about it.
function trustMessage(flags) {
  if (!(flags & 1)) return "Not calibrated yet: run the relative calibration with the arm still, extended.";
  const st = methodStatus || {};
  const moved = st.movement_s ? ` (${st.movement_s.toFixed(0)} s of movement so far)` : "";
  return `Learning the elbow's axis: flex and extend the elbow fully a few times${moved}.`;
}

function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/api/live`);
  ws.onopen = () => { $("conn").textContent = "live"; $("conn").className = "pill ok"; };
  ws.onclose = () => {
    $("conn").textContent = "disconnected — retrying"; $("conn").className = "pill bad";
    setTimeout(connect, 1000);
  };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "joint") {
      now = m.t; angle.push(m.t, [m.angle_deg]); euler.push(m.t, m.euler_deg); dirty = true;
      $("angle").textContent = m.angle_deg.toFixed(1);
      if (m.flags & 1) {
        rom = rom ? [Math.min(rom[0], m.angle_deg), Math.max(rom[1], m.angle_deg)] : [m.angle_deg, m.angle_deg];
        $("rom").textContent = (rom[1] - rom[0]).toFixed(0);
      }
      $("trust").hidden = !(m.flags & 4);
      if (m.flags & 4) $("trust").textContent = trustMessage(m.flags);
    } else if (m.type === "encoder") {
      encoder.push(m.t, [m.angle_deg]); dirty = true;
    } else if (m.type === "status") {
      showStatus(m.status);
    } else if (m.type === "reference_progress") {
      $("guidance").textContent = `Keep the arm still and extended… ${Math.ceil(m.remaining_s)} s`;
    } else if (m.type === "device_fault") {
      $("message").textContent = `${m.port}: ${m.fault}`;
    } else if (m.type === "lagged") {
      $("message").textContent = `This screen fell behind and skipped ${m.missed} updates; the recording is complete.`;
    }
  };
}
connect();

async function post(path, body) {
  $("message").textContent = "";
  const r = await fetch(path, { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body || {}) });
  const v = await r.json().catch(() => ({}));
  if (!r.ok) { $("message").textContent = v.error || `error ${r.status}`; throw new Error(v.error); }
  return v;
}

$("btn-frequency").onclick = async () => {
  const v = await post("/api/acquisition/frequency", { seconds: 5 });
  $("message").textContent = v.boards.map((b) => `${b.role}: ${b.rate_hz ? b.rate_hz.toFixed(2) : "–"} Hz`).join(", ");
};
$("btn-reference").onclick = async () => {
  rom = null;
  const v = await post("/api/acquisition/relative-calibration", { seconds: 30 }).finally(() => ($("guidance").textContent = ""));
  $("message").textContent = `Reference set (offset ${v.offset_deg.toFixed(1)}°).`;
};
$("btn-start").onclick = async () => {
  const pid = $("patient").value;
  const v = await post("/api/acquisition/start", {
    patient_id: pid ? Number(pid) : null,
    configuration: $("configuration").value,
    inclination_deg: Number($("inclination").value),
    notes: $("notes").value,
  });
  $("message").textContent = `Recording session ${v.session_id}.`;
  loadSessions();
};
$("btn-stop").onclick = async () => {
  const v = await post("/api/acquisition/stop");
  $("message").textContent = `Session ${v.session_id} saved (${v.rows_written} rows).`;
  loadSessions();
};

let patients = [];
async function loadPatients() {
  const v = await (await fetch("/api/patients?limit=500")).json();
  patients = v.items;
  const keep = $("patient").value;
  $("patient").innerHTML = `<option value="">— none —</option>` +
    patients.map((p) => `<option value="${p.id}">${escapeHtml(p.name)}</option>`).join("");
  $("patient").value = keep;
}
$("btn-add-patient").onclick = async () => {
  const name = $("new-patient").value.trim();
  if (!name) { $("message").textContent = "Type a name or a pseudonymous code first."; return; }
  const p = await post("/api/patients", { name });
  $("new-patient").value = "";
  await loadPatients();
  $("patient").value = String(p.id);
};

function escapeHtml(s) {
  return String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
}

async function loadSessions() {
  const v = await (await fetch("/api/sessions?limit=20")).json();
  const names = Object.fromEntries(patients.map((p) => [p.id, p.name]));
  const rows = await Promise.all(v.items.map(async (s) => {
    const res = await (await fetch(`/api/sessions/${s.id}/results`)).json();
    const sess = res.items.find((r) => r.segment === "session");
    const rmse = sess ? `${sess.rmse_deg.toFixed(2)}°` : `<button data-validate="${s.id}">Validate</button>`;
    const links = ["joint", "upper", "forearm", "encoder"]
      .map((st) => `<a href="/api/sessions/${s.id}/export?format=csv&stream=${st}" download>${st}</a>`).join(" ");
    return `<tr><td>${s.id}</td><td>${escapeHtml(names[s.patient_id] || "–")}</td><td>${s.started_at.slice(0, 19).replace("T", " ")}</td>` +
      `<td>${s.status}</td><td>${s.configuration} ${s.inclination_deg}°</td><td>${rmse}</td><td>${links}</td></tr>`;
  }));
  $("sessions").innerHTML = rows.join("");
}
$("sessions").onclick = async (e) => {
  const id = e.target.dataset && e.target.dataset.validate;
  if (!id) return;
  try { await post(`/api/sessions/${id}/validate`); } finally { loadSessions(); }
};
loadPatients().then(loadSessions);
$("algorithm").onchange = (e) => post("/api/acquisition/algorithm", { algorithm: e.target.value });
$("joint-method").onchange = (e) => post("/api/acquisition/method", { method: e.target.value });
$("btn-connect").onclick = () => post("/api/devices", { port: $("port").value });
$("devices").onclick = async (e) => {
  const port = e.target.dataset && e.target.dataset.cal;
  if (!port) return;
  e.target.disabled = true;
  $("guidance").textContent = "Keep the board still while it calibrates…";
  try {
    const v = await post("/api/devices/gyro-calibration", { port, samples: 1000 });
    $("message").textContent = `${port}: gyroscope calibration ${v.status}`;
  } finally { $("guidance").textContent = ""; }
};
fetch("/api/ports").then((r) => r.json()).then((v) => {
  $("ports").innerHTML = v.ports.map((p) => `<option value="${p}">`).join("");
});
