// Gonio dashboard: the page's entry. It logs in (or runs the first-run
// setup), loads the server's definitions, opens the live feed and hands
// each message to the module it concerns, and shows the view the address
// asks for. Nothing here holds state the server does not: a reload picks
// the session up where it is.
//
//   api.js        every request, and where its errors are shown
//   views.js      the views and their addresses (#/live, #/sessions/40, …)
//   live.js       the read-out and the live plots, the server's status
//   devices.js    the devices table and connecting a port
//   recording.js  calibrations, Start and Stop with their guards
//   records.js    patients, sessions, a session's page, progress
//   account.js    password, API tokens, accounts, the audit log
//   exercise.js, assessment.js   biofeedback and the guided assessment
import { $, fill, h } from "./dom.js";
import { at, getJson, hooks, post, showMessage, station } from "./api.js";
import { loadDefinitions } from "./definitions.js";
import { labelTableCells, startRouter } from "./views.js";
import { clearLive, onEncoder, onJoint, resizeLivePlots, showStatus } from "./live.js";
import { fillRecordingOptions } from "./recording.js";
import { fillPatientOptions, loadPatients, loadProgress, loadSessions, onRecordsRoute, resizeSessionPlot } from "./records.js";
import { loadAudit, loadTokens, loadUsers } from "./account.js";
import { guidedRecordingStopped, guideRepetition } from "./assessment.js";

let me = null, setupNeeded = false;
// The view is shown from the first moment; what the address asks for
// (a session, a patient) once logged in and the patients are known.
let route = { view: "live" };
hooks.inLiveView = () => route.view === "live";
hooks.loggedOut = (why) => showGate(why);

function resizePlots() {
  resizeLivePlots();
  resizeSessionPlot();
}
window.addEventListener("resize", resizePlots);
startRouter((r) => { route = r; if (me) onRecordsRoute(r); requestAnimationFrame(resizePlots); });
labelTableCells();

// ---- the live feed -----------------------------------------------------------

let socket = null;
function connect() {
  if (!me) return;
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}${at("/live")}`);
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
    // A station left behind says nothing more here.
    if (socket !== ws) return;
    const m = JSON.parse(ev.data);
    switch (m.type) {
      case "joint": onJoint(m); break;
      case "encoder": onEncoder(m); break;
      case "status": showStatus(m.status); break;
      case "reference_progress": {
        const total = Number($("reference-seconds").value);
        $("reference-progress").hidden = false;
        $("reference-progress").max = total;
        $("reference-progress").value = total - m.remaining_s;
        $("guidance").textContent = m.waiting_s === undefined
          ? `Keep the arm still and fully extended… ${Math.ceil(m.remaining_s)} s`
          : `The arm moved: waiting for it to be still for a second (at most ${Math.ceil(m.waiting_s)} s more)…`;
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

// ---- stations -------------------------------------------------------------------

const STATION_KEY = "gonio.station";
let stations = [];
/// The header's station menu: this server's stations, those recording
/// marked; refreshed every few seconds (another room may start or stop).
async function loadStations() {
  const v = await getJson("/api/stations");
  stations = v.items;
  const menu = $("station");
  if (document.activeElement !== menu) {
    fill(menu, stations.map((st) => h("option", { value: String(st.id) },
      `${st.name}${st.recording ? ` — recording (session ${st.recording.session_id})` : ""}`)));
  }
  showStation();
}
/// The chosen station in the header (a menu with several, a name with one).
function showStation() {
  if (document.activeElement !== $("station")) $("station").value = String(station.id);
  $("station-pick").hidden = stations.length < 2;
  const mine = stations.find((st) => st.id === station.id);
  station.name = mine ? mine.name : "";
  $("station-name").textContent = stations.length < 2 && mine ? mine.name : "";
}
/// Drives another station: its live feed, devices and recording.
function useStation(id) {
  if (!stations.some((st) => st.id === id)) id = stations.length ? stations[0].id : 1;
  if (id === station.id && socket) return;
  station.id = id;
  localStorage.setItem(STATION_KEY, String(id));
  clearLive();
  if (socket) { const ws = socket; socket = null; ws.close(); }
  // Shown only if this is still the station chosen when it answers: a
  // late answer for the room left must not fill this room's tables.
  getJson(at("/acquisition")).then((a) => { if (station.id === id && a && a.devices) showStatus(a); }).catch(() => {});
  connect();
  showStation();
}
$("station").onchange = (e) => useStation(Number(e.target.value));
setInterval(() => { if (me) loadStations().catch(() => {}); }, 3000);

// ---- login -------------------------------------------------------------------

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
  }).catch(() => null);
  if (!r) { $("gate-error").textContent = "The Gonio server does not answer: check that it is running."; return; }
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
  // The flag bits, stream names and vocabularies, before any live message
  // is read or any menu is used.
  try {
    await loadDefinitions(getJson);
  } catch (e) {
    showMessage(`The server's definitions could not be loaded (${e.message}): reload the page.`, true);
    return;
  }
  fillPatientOptions();
  fillRecordingOptions();
  // The station this browser drove last (a tablet stays in its room), and
  // a reload mid-session shows where its recording is.
  try {
    await loadStations();
  } catch (e) {
    showMessage(`The server's stations could not be loaded (${e.message}): reload the page.`, true);
    return;
  }
  useStation(Number(localStorage.getItem(STATION_KEY)) || stations[0].id);
  loadPatients().then(() => {
    const kept = sessionStorage.getItem("gonio.patient");
    if (kept) $("patient").value = kept;
    if ($("patient").value !== kept) $("patient").value = "";
    loadSessions();
    loadProgress();
    onRecordsRoute(route);
  }).catch(() => {});
  loadTokens().catch(() => {});
  if (user.role === "admin") { loadUsers().catch(() => {}); loadAudit().catch(() => {}); }
}

fetch("/api/me").then(async (r) => (r.ok ? start((await r.json()).user) : showGate())).catch(() => showGate());
