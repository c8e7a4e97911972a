// How the dashboard and the report say the same things: numbers, the
// movement's name, the extension, an exercise's counts. One place, so the
// screen and the paper cannot word a figure differently.

/// A number with `d` decimals; "–" for none, and never "-0".
export function fmt(v, d = 1) {
  if (v === null || v === undefined || !Number.isFinite(Number(v))) return "–";
  const s = Number(v).toFixed(d);
  return Number(s) === 0 ? (0).toFixed(d) : s;
}

const MOVEMENT = { flexion_extension: "flexion–extension", pronation_supination: "pronation–supination" };
export const movementName = (m) => MOVEMENT[m] || m;

/// Full extension, a deficit or hyperextension (an assessment's).
export function extensionText(a) {
  if (Math.abs(a.extension_deg) < 0.5) return "full extension";
  return a.hyperextension_deg > 0 ? `hyperextension ${fmt(a.hyperextension_deg, 0)}°` : `extension deficit ${fmt(a.extension_deficit_deg, 0)}°`;
}

/// "1 repetition", "3 repetitions".
export const count = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;

/// A stored exercise's counts (they exist once the recording stopped).
export function exerciseCounts(x) {
  if (x.repetitions === undefined) return "not counted (the recording did not stop normally)";
  return `${count(x.repetitions, "repetition")} held (goal ${x.target.goal_reps})` +
    (x.attempts_not_held ? `, ${x.attempts_not_held} not held long enough` : "") +
    (x.best_deg != null ? `; highest ${fmt(x.best_deg, 0)}°` : "");
}
