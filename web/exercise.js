// The exercise panel: a target band (reach 110°, within 5°, hold 2 s), the
// goal in repetitions, the angle's colour in the band, an audio cue when a
// hold completes, and a counter a patient reads from 2 m. The count is the
// server's (`assessment::exercise`, fed every recorded angle; each joint
// message carries it), so what the page shows is what is stored with the
// session; the page only sends the target with Start and gives the cues.
const $ = (id) => document.getElementById(id);

/// The target to send with Start, or null when no exercise is set.
export function exerciseTarget() {
  if (!$("ex-on").checked) return null;
  return {
    target_deg: Number($("ex-target").value),
    band_deg: Number($("ex-band").value),
    hold_s: Number($("ex-hold").value),
    goal_reps: Math.round(Number($("ex-goal").value)),
  };
}

// Web Audio needs a user's gesture to start: made on the first click on the
// panel or Start. One cue at a time: a cue while one sounds is dropped.
let audio = null;
let cueUntil = 0;
export function unlockAudio() {
  try {
    audio = audio || new AudioContext();
    if (audio.state === "suspended") audio.resume();
  } catch { audio = null; }
}
function cue(kind) {
  if (!audio || !$("ex-sound").checked) return;
  const now = audio.currentTime;
  if (now < cueUntil) return;
  // A repetition: two rising notes; reaching the band: one short, lower.
  const notes = kind === "repetition" ? [[660, 0, 0.12], [990, 0.13, 0.22]] : [[520, 0, 0.08]];
  for (const [hz, at, len] of notes) {
    const o = audio.createOscillator(), g = audio.createGain();
    o.frequency.value = hz;
    g.gain.setValueAtTime(0.0001, now + at);
    g.gain.exponentialRampToValueAtTime(0.25, now + at + 0.01);
    g.gain.exponentialRampToValueAtTime(0.0001, now + at + len);
    o.connect(g).connect(audio.destination);
    o.start(now + at);
    o.stop(now + at + len + 0.02);
  }
  cueUntil = now + notes[notes.length - 1][1] + notes[notes.length - 1][2];
  $("ex-counter").dataset.cues = String(Number($("ex-counter").dataset.cues || 0) + 1);
}

/// One joint message: colour, counter, hold progress, cue.
export function showExercise(m, trusted) {
  const angle = $("angle");
  const target = m.exercise ? m.exercise.target : exerciseTarget();
  if (!target) {
    angle.classList.remove("in-band");
    $("ex-live").hidden = true;
    return;
  }
  const inBand = trusted && m.angle_deg >= target.target_deg - target.band_deg;
  angle.classList.toggle("in-band", inBand);
  $("ex-live").hidden = false;
  $("ex-goal-shown").textContent = String(target.goal_reps);
  const ex = m.exercise;
  if (!ex) {
    $("ex-state").textContent = "Start recording to count.";
    return;
  }
  $("ex-reps").textContent = String(ex.repetitions);
  const held = ex.phase === "holding" ? Math.min(1, target.hold_s > 0 ? ex.held_s / target.hold_s : 1) : 0;
  $("ex-hold-progress").value = held;
  const done = ex.repetitions >= target.goal_reps;
  $("ex-state").textContent = done ? "Goal reached. Well done!"
    : ex.phase === "holding" ? `Hold… ${Math.max(0, target.hold_s - ex.held_s).toFixed(1)} s`
    : ex.phase === "returning" ? "Now back down."
    : `Reach ${target.target_deg}°.`;
  $("ex-counter").classList.toggle("done", done);
  if (ex.event === "repetition" || ex.event === "reached") cue(ex.event);
}

/// The patient's view: the angle and the counter alone, large, full screen.
export function setupPatientView() {
  const toggle = (on) => {
    document.body.classList.toggle("patient-view", on);
    $("ex-fullscreen").textContent = on ? "Back to the therapist's view" : "Patient view (full screen)";
    if (on && document.documentElement.requestFullscreen) document.documentElement.requestFullscreen().catch(() => {});
    if (!on && document.fullscreenElement) document.exitFullscreen().catch(() => {});
  };
  $("ex-fullscreen").onclick = () => { unlockAudio(); toggle(!document.body.classList.contains("patient-view")); };
  document.addEventListener("keydown", (e) => { if (e.key === "Escape") toggle(false); });
  for (const id of ["ex-on", "ex-sound"]) $(id).addEventListener("change", unlockAudio);
}
