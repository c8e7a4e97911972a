// The recording's controls: the calibrations (frequency, the reference
// pose, a reset), the algorithm and method, Start and Stop with their
// guards, and the guided assessment's start and stop.
import { $ } from "./dom.js";
import { at, HttpError, post, say, showMessage } from "./api.js";
import { defs, fillOptions } from "./definitions.js";
import { label } from "./words.js";
import { exerciseTarget, setupPatientView, unlockAudio } from "./exercise.js";
import { setupGuidedAssessment } from "./assessment.js";
import { measureFrequency } from "./devices.js";
import { recordingNow, referencedNow, resetRom } from "./live.js";
import { loadProgress, loadSessions, showSession } from "./records.js";

/// The algorithm and method menus, from the server's lists.
export function fillRecordingOptions() {
  fillOptions($("algorithm"), defs.algorithms, (v) => label("algorithms", v));
  fillOptions($("joint-method"), defs.methods, (v) => label("methods", v));
}

$("btn-frequency").onclick = async () => {
  showMessage("Measuring the sampling frequency for 5 s…");
  showMessage(await measureFrequency());
};
$("btn-reset-calibration").onclick = async () => {
  if (!confirm("Forget the reference pose and both boards' gyroscope calibrations? Calibrate again before recording.")) return;
  try {
    await post(at("/acquisition/reset-calibration"));
    showMessage("Calibration reset: calibrate each board's gyroscope and take the reference pose again.");
  } catch (e) {
    if (e.status) showMessage(`Not reset: ${e.message}`, true);
  }
};

// Until when the reference pose is being taken (ms since the epoch), or 0.
let referenceUntil = 0;
$("btn-reference").onclick = async () => {
  const seconds = Number($("reference-seconds").value);
  resetRom();
  $("btn-reference").disabled = true;
  $("guidance").textContent = `Keep the arm still and fully extended… ${seconds} s`;
  referenceUntil = Date.now() + seconds * 1000;
  const ifMoving = $("reference-if-moving").value;
  try {
    const v = await post(at("/acquisition/relative-calibration"), { seconds, if_moving: ifMoving });
    showMessage(referenceSaid(v));
  } finally {
    referenceUntil = 0;
    $("btn-reference").disabled = false;
    $("guidance").textContent = "";
    $("reference-progress").hidden = true;
  }
};

/// What the therapist is told of an accepted reference pose.
function referenceSaid(v) {
  const at = v.pose ? v.pose.at_s : 0;
  switch (v.pose && v.pose.kind) {
    case "later_still":
      return `Reference pose set: the arm moved at first, so 0° is the pose held still ${at.toFixed(0)} s in (the pose it is in now).`;
    case "functional":
      return `Reference pose set from the movement: 0° is the pose the arm passed through most slowly, ${at.toFixed(1)} s in (not a still pose${v.encoder_zeroed ? "" : "; the encoder was not zeroed"}).`;
    default:
      return "Reference pose set: 0° is the pose just held.";
  }
}

/// Starts a recording with the session fields on the page, `over` taking
/// precedence (the guided assessment's side, movement and protocol); null
/// when the therapist thought again. A refusal is said at `saidAt`.
async function startRecording(over = {}, saidAt = "start-said") {
  const pid = $("patient").value;
  // Guards: a recording begun while the reference pose is taken (the server
  // refuses it too), one nobody can find later, or angles with no reference.
  if (referenceUntil) {
    const left = Math.max(1, Math.ceil((referenceUntil - Date.now()) / 1000));
    say(saidAt, `The relative calibration is running: wait until it ends (about ${left} s), then start.`, true);
    return null;
  }
  if (!pid && !confirm("No patient is chosen: record anyway? The session will belong to no patient.")) return null;
  if (!referencedNow() && !confirm("The reference pose is not set (Relative calibration): the angles will be untrusted until it is. Record anyway?")) return null;
  unlockAudio();
  const exercise = exerciseTarget();
  const v = await post(at("/acquisition/start"), {
    ...(exercise ? { exercise } : {}),
    patient_id: pid ? Number(pid) : null,
    side: $("side").value,
    movement: $("movement").value,
    configuration: $("configuration").value,
    inclination_deg: Number($("inclination").value),
    notes: $("notes").value,
    ...over,
  }, saidAt);
  resetRom();
  say(saidAt, `Recording session ${v.session_id}.`);
  loadSessions();
  return v.session_id;
}
$("btn-start").onclick = () => startRecording().catch(() => {});

// One Stop per recording: a second click while the first is on its way, or
// one that comes after it was answered (the 0.5 s status may have enabled
// the button again meanwhile) keeps "Session N saved" instead of being
// told "not recording".
let stopping = false, saved = null;
async function stopRecording() {
  if (stopping) return null;
  stopping = true;
  $("btn-stop").disabled = true;
  try {
    const v = await post(at("/acquisition/stop"), {}, "start-said");
    saved = `Session ${v.session_id} saved (${v.rows_written} rows).`;
    say("start-said", saved);
    await loadSessions();
    return v.session_id;
  } catch (e) {
    if (e instanceof HttpError && e.status === 409 && saved && !recordingNow()) say("start-said", saved);
    return null;
  } finally {
    stopping = false;
  }
}
$("btn-stop").onclick = async () => {
  const id = await stopRecording();
  if (id !== null) { showSession(id); loadProgress(); }
};

setupPatientView();
setupGuidedAssessment({
  start: (over) => startRecording(over, "ga-guide"),
  stop: () => stopRecording(),
  done: (id) => { showSession(id); loadProgress(); },
});
$("algorithm").onchange = (e) => post(at("/acquisition/algorithm"), { algorithm: e.target.value });
$("joint-method").onchange = (e) => post(at("/acquisition/method"), { method: e.target.value });
