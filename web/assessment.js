// The guided assessment: the therapist picks the side, the movement and
// active or passive, and presses Begin; the page records a session of that
// kind and guides ("start fully extended… flex as far as you can… and
// back"), lists each repetition as the server finds it (the same finder
// the session's assessment runs, so the live list and the saved figures
// agree), and stops by itself after the repetitions asked for. The prompts
// follow the live angle; only the server counts. Pronation–supination is
// measured by the joint angle `pronation` (the forearm board on the back of
// the hand): a repetition is one turn into pronation and one into
// supination, each from the thumb-up pose.
import { count, fmt } from "./words.js";

const $ = (id) => document.getElementById(id);
const TURN_DEG = 10; // the prompt turns to "back" once the angle has come down this far from its top

let running = null; // { sessionId, goal, found, top, side, rotation, turns: {pronation, supination}, last }
let deps = null;

/// `start(body)` → session id, `stop()`, `done(sessionId)`: the dashboard's.
export function setupGuidedAssessment(d) {
  deps = d;
  $("ga-begin").onclick = begin;
  $("ga-stop").onclick = () => finish("Stopped before the repetitions asked for.");
}

function say(text) {
  $("ga-guide").textContent = text;
}

async function begin() {
  if (running) return;
  const side = $("ga-side").value, movement = $("ga-movement").value, mode = $("ga-mode").value;
  const goal = Math.max(1, Math.min(20, Math.round(Number($("ga-reps").value) || 3)));
  const rotation = movement === "pronation_supination";
  if (rotation && $("joint-method").value !== "pronation") {
    say("Pronation–supination needs its own joint angle: strap the forearm board on the back of the hand, choose " +
      "Calibration › Joint angle › Pronation–supination, take the reference pose (arm hanging, palm against the thigh), then Begin.");
    return;
  }
  $("ga-list").replaceChildren();
  let id;
  try {
    id = await deps.start({ side, movement, protocol: `assessment-${mode}`, notes: `${mode} range of motion, guided` });
  } catch (e) {
    say(`Could not begin: ${e.message}`);
    return;
  }
  if (id === null) return; // the therapist thought again
  running = { sessionId: id, goal, found: 0, top: null, side, rotation, turns: { pronation: 0, supination: 0 }, last: null };
  $("ga-begin").disabled = true;
  $("ga-stop").disabled = false;
  if (rotation) say(HOLD);
  else say(mode === "passive"
    ? "Move the patient's elbow: start fully extended…"
    : "Start with the elbow fully extended, relaxed…");
}

const HOLD = "Upper arm against the side, elbow bent to 90°, thumb up: hold still for a second…";

/// The prompt of a pronation–supination test at angle `a` (pronation
/// positive, 0° thumb up).
function guideRotation(r, a, trusted) {
  if (!trusted) {
    say(`${HOLD} then turn the palm down as far as it goes, and up as far as it goes (grey until Gonio has learned the forearm's axis).`);
    return;
  }
  const way = a > 0 ? "down" : "up";
  if (Math.abs(a) > 15) {
    if (r.top === null || Math.abs(a) > Math.abs(r.top) || Math.sign(a) !== Math.sign(r.top)) r.top = a;
    say(Math.abs(r.top) - Math.abs(a) >= TURN_DEG ? "…and back to thumb up." : `Palm ${way}, further… as far as it goes.`);
  } else {
    r.top = null;
    say(r.last === "pronation" ? "Now turn the palm up as far as it goes…" : "Turn the palm down as far as it goes…");
  }
}

/// Every live joint message: the prompt.
export function guideJoint(m, trusted) {
  if (!running) return;
  if (!trusted) {
    if (running.rotation) guideRotation(running, m.angle_deg, false);
    else say("Flex and extend the elbow fully a few times: Gonio is learning its axis (grey values).");
    return;
  }
  const a = m.angle_deg;
  const r = running;
  if (r.rotation) { guideRotation(r, a, true); return; }
  if (r.top === null || a > r.top) r.top = a;
  if (r.top - a >= TURN_DEG && r.top > 30) say("…and back to full extension.");
  else if (a < 20) say(`${r.found ? "Again: f" : "F"}lex the elbow as far as you can…`);
  else say("Further… as far as you can.");
}

/// A repetition found by the server.
export function guideRepetition(m) {
  if (!running || m.session_id !== running.sessionId) return;
  const rep = m.repetition;
  if (running.rotation) { rotationTurn(m); return; }
  running.found = m.number;
  running.top = null;
  const arc = rep.peak_deg - Math.min(rep.start_deg, rep.end_deg);
  const row = document.createElement("li");
  row.textContent = `Repetition ${m.number}: from ${fmt(rep.start_deg, 0)}° to ${fmt(rep.peak_deg, 0)}° and back to ${fmt(rep.end_deg, 0)}° (arc ${fmt(arc, 0)}°)`;
  $("ga-list").append(row);
  if (running.found >= running.goal) finish(`Done: ${count(running.found, "repetition")} of the ${running.side} elbow.`);
}

/// A turn of a pronation–supination test: listed, and the test done once
/// both ways have been turned as often as asked.
function rotationTurn(m) {
  const r = running, rep = m.repetition, kind = m.turn;
  if (kind !== "pronation" && kind !== "supination") return;
  r.turns[kind] += 1;
  r.last = kind;
  r.top = null;
  const row = document.createElement("li");
  row.textContent = `Turn ${m.number}: ${kind} to ${fmt(rep.peak_deg, 0)}° and back to ${fmt(rep.end_deg, 0)}°`;
  $("ga-list").append(row);
  if (r.turns.pronation >= r.goal && r.turns.supination >= r.goal) {
    finish(`Done: ${count(r.goal, "repetition")} of pronation and supination of the ${r.side} forearm.`);
  }
}

async function finish(text) {
  if (!running) return;
  const id = running.sessionId;
  running = null;
  $("ga-begin").disabled = false;
  $("ga-stop").disabled = true;
  say(text);
  try {
    await deps.stop();
  } finally {
    deps.done(id);
  }
}

/// The recording ended some other way (Stop and save, a full disk): the
/// guidance ends with it.
export function guidedRecordingStopped(sessionId) {
  if (!running || running.sessionId !== sessionId) return;
  running = null;
  $("ga-begin").disabled = false;
  $("ga-stop").disabled = true;
  say("The recording was stopped.");
}
