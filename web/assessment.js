// The guided assessment: the therapist picks the side, the movement and
// active or passive, and presses Begin; the page records a session of that
// kind and guides ("start fully extended… flex as far as you can… and
// back"), lists each repetition as the server finds it (the same finder
// the session's assessment runs, so the live list and the saved figures
// agree), and stops by itself after the repetitions asked for. The prompts
// follow the live angle; only the server counts.
import { count, fmt } from "./words.js";

const $ = (id) => document.getElementById(id);
const TURN_DEG = 10; // the prompt turns to "back" once the angle has come down this far from its top

let running = null; // { sessionId, goal, found, top, side }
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
  $("ga-list").replaceChildren();
  let id;
  try {
    id = await deps.start({ side, movement, protocol: `assessment-${mode}`, notes: `${mode} range of motion, guided` });
  } catch (e) {
    say(`Could not begin: ${e.message}`);
    return;
  }
  if (id === null) return; // the therapist thought again
  running = { sessionId: id, goal, found: 0, top: null, side };
  $("ga-begin").disabled = true;
  $("ga-stop").disabled = false;
  say(mode === "passive"
    ? "Move the patient's elbow: start fully extended…"
    : "Start with the elbow fully extended, relaxed…");
}

/// Every live joint message: the prompt.
export function guideJoint(m, trusted) {
  if (!running) return;
  if (!trusted) {
    say("Flex and extend the elbow fully a few times: Gonio is learning its axis (grey values).");
    return;
  }
  const a = m.angle_deg;
  const r = running;
  if (r.top === null || a > r.top) r.top = a;
  if (r.top - a >= TURN_DEG && r.top > 30) say("…and back to full extension.");
  else if (a < 20) say(`${r.found ? "Again: f" : "F"}lex the elbow as far as you can…`);
  else say("Further… as far as you can.");
}

/// A repetition found by the server.
export function guideRepetition(m) {
  if (!running || m.session_id !== running.sessionId) return;
  const rep = m.repetition;
  running.found = m.number;
  running.top = null;
  const arc = rep.peak_deg - Math.min(rep.start_deg, rep.end_deg);
  const row = document.createElement("li");
  row.textContent = `Repetition ${m.number}: from ${fmt(rep.start_deg, 0)}° to ${fmt(rep.peak_deg, 0)}° and back to ${fmt(rep.end_deg, 0)}° (arc ${fmt(arc, 0)}°)`;
  $("ga-list").append(row);
  if (running.found >= running.goal) finish(`Done: ${count(running.found, "repetition")} of the ${running.side} elbow.`);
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
