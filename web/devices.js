// The devices table: each board and the encoder with its port, role,
// state, rate, errors and gyroscope calibration; connecting a port by hand,
// and what to say when a device drops out.
import { $, fill, h } from "./dom.js";
import { at, call, post, say } from "./api.js";
import { fmt } from "./words.js";

const ROLE_NAMES = { upper_arm: "upper arm", forearm: "forearm", encoder: "encoder" };
/// A device's role as a therapist says it.
export const roleName = (role) => ROLE_NAMES[role] || role;
/// States that are not a problem.
export const OK_STATES = ["streaming", "connected", "calibrating", "connecting"];
// 1000 samples: about 10 s at 104 Hz, still long enough for a bias below
// the noise (the firmware's own default, 4000, takes ~40 s).
const GYRO_CAL_SAMPLES = 1000;

/// A device in trouble, in words: which, what, and what to do.
export function deviceProblem(d, recording) {
  const who = d.role ? roleName(d.role) : d.port;
  const what = d.state === "unplugged" ? "is unplugged" : d.state === "not answering" ? "stopped answering" : `reports ${d.state}`;
  const rec = recording ? " The recording goes on and marks the gap." : "";
  return `${who} (${d.port}) ${what}${d.last_error ? `: ${d.last_error}` : ""}. Check its cable and that the board is powered (LED on); it reconnects by itself.${rec}`;
}

// A gyroscope calibration's outcome (the board's, see
// firmware/src/calibration) with what to do about it.
const GYRO_OUTCOME = {
  ok: "ok",
  moved: "the board moved: lay it down still and calibrate again",
  bias_out_of_range: "its bias is out of range: calibrate again with the board still; if it repeats, the board needs service",
  aborted: "interrupted: calibrate again",
};
const gyroOutcome = (status) => GYRO_OUTCOME[status] || status;

const calibrating = new Set();
let shown = [];
/// Rows keyed by port, rebuilt only when what their controls show changes
/// (role, kind, a calibration running); the live figures update in place,
/// so a focused button or an open role menu survives the 2 Hz updates.
export function renderDevices(devices) {
  shown = devices;
  const body = $("devices");
  const seen = new Set();
  devices.forEach((d, i) => {
    seen.add(d.port);
    const cal = d.gyro_calibration;
    const sig = [d.kind, d.role, calibrating.has(d.port), cal && cal.status, cal && cal.std_dps && cal.std_dps.join()].join("|");
    let tr = [...body.rows].find((r) => r.dataset.port === d.port);
    if (!tr || tr.dataset.sig !== sig) {
      const fresh = row(d, cal, sig);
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
    tr.querySelector('[data-f="errors"]').textContent = `${d.crc_errors + d.frame_errors} / ${d.dropped_samples} errors`;
  });
  [...body.rows].filter((r) => !seen.has(r.dataset.port)).forEach((r) => r.remove());
}

function row(d, cal, sig) {
  const tr = h("tr", { dataset: { port: d.port, sig } });
  const roles = d.kind === "encoder" ? ["encoder"] : ["upper_arm", "forearm"];
  const roleSel = h("select", { dataset: { role: d.port }, "aria-label": `Role of ${d.port}` },
    h("option", { value: "" }, "—"), roles.map((r) => h("option", { value: r }, roleName(r))));
  roleSel.value = roles.includes(d.role) ? d.role : "";
  // The encoder has no gyroscope.
  const calText = d.kind === "encoder" ? "–" : calibrating.has(d.port) ? "keep the board still (≈10 s)…"
    : cal ? `${gyroOutcome(cal.status)}${cal.status === "ok" && cal.std_dps ? `, noise ${fmt(Math.max(...cal.std_dps), 3)} °/s` : ""}` : "not calibrated";
  const calBtn = d.kind === "imu"
    ? h("button", { dataset: { cal: d.port }, disabled: calibrating.has(d.port), "aria-label": `Calibrate the gyroscope of ${d.port}` }, "Calibrate")
    : null;
  // The port's last part ("ttyACM0"): a whole path wraps the column letter
  // by letter; the path is the cell's title.
  // State, rate and errors in one cell: seven columns do not fit half a
  // laptop's screen.
  fill(tr, h("td", { title: d.port }, h("span", { class: "port" }, d.port.split("/").pop()), " ",
    h("button", { class: "small", dataset: { disconnect: d.port }, "aria-label": `Disconnect ${d.port}` }, "Disconnect")),
    h("td", {}, roleSel),
    h("td", {}, h("span", { "data-f": "state" }), h("br"), h("span", { class: "sub", "data-f": "rate" }), " · ",
      h("span", { class: "sub", "data-f": "errors", title: "CRC and frame errors / lost samples" })),
    h("td", {}, calText, calBtn && " ", calBtn));
  return tr;
}

$("devices").onclick = async (e) => {
  const cal = e.target.dataset.cal, disc = e.target.dataset.disconnect;
  if (cal) {
    calibrating.add(cal);
    renderDevices(shown);
    try {
      const v = await post(at("/devices/gyro-calibration"), { port: cal, samples: GYRO_CAL_SAMPLES }, "devices-said");
      say("devices-said", `${cal}: gyroscope calibration ${gyroOutcome(v.status || "ok")}.`, v.status && v.status !== "ok");
    } finally {
      calibrating.delete(cal);
      renderDevices(shown);
    }
  } else if (disc) {
    await post(at("/devices/disconnect"), { port: disc }, "devices-said");
    say("devices-said", `${disc} disconnected.`);
  }
};
$("devices").onchange = (e) => {
  const port = e.target.dataset.role;
  if (port && e.target.value) call("PUT", at("/devices/role"), { port, role: e.target.value }, "devices-said");
};
$("btn-connect").onclick = async () => {
  const port = $("port").value.trim();
  if (!port) { say("devices-said", "Type the board's port first (Find ports lists them).", true); return; }
  await post(at("/devices"), { port }, "devices-said");
  say("devices-said", `Connecting ${port}…`);
};
$("btn-ports").onclick = async () => {
  const v = await call("GET", "/api/ports", undefined, "devices-said");
  const ports = (v.ports || []).map((p) => p.port || p);
  fill($("ports"), ports.map((p) => h("option", { value: p })));
  say("devices-said", ports.length ? `Found: ${ports.join(", ")}` : "No serial ports found: check the cable.");
};

/// The sampling frequency measured over 5 s, per board.
export async function measureFrequency() {
  const v = await post(at("/acquisition/frequency"), { seconds: 5 });
  return v.boards.map((b) => `${roleName(b.role) || b.port}: ${b.rate_hz ? b.rate_hz.toFixed(2) : "–"} Hz`).join(", ");
}
