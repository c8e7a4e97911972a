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

/// What a session measured: "left elbow", "right forearm" (pronation–
/// supination is the forearm's), or that the side was not recorded.
export const measured = (s) =>
  s.side ? `${s.side} ${s.movement === "pronation_supination" ? "forearm" : "elbow"}` : "side not recorded";

/// Full extension, a deficit or hyperextension (an assessment's).
export function extensionText(a) {
  if (Math.abs(a.extension_deg) < 0.5) return "full extension";
  return a.hyperextension_deg > 0 ? `hyperextension ${fmt(a.hyperextension_deg, 0)}°` : `extension deficit ${fmt(a.extension_deficit_deg, 0)}°`;
}

/// "1 repetition", "3 repetitions".
export const count = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;

/// Whether an assessment (the server's figures) is of pronation–supination.
export const isPronation = (a) => a.movement === "pronation_supination";

/// An assessment's figures in one line (without the untrusted share).
export function assessmentSummary(a) {
  if (isPronation(a)) {
    return `${count(a.pronations.length, "turn")} into pronation, ${count(a.supinations.length, "turn")} into supination · ` +
      `maximum pronation ${fmt(a.max_pronation_deg, 0)}° · maximum supination ${fmt(a.max_supination_deg, 0)}° · arc ${fmt(a.arc_deg, 0)}°`;
  }
  return `${count(a.repetitions.length, "repetition")} · maximum flexion ${fmt(a.max_flexion_deg, 0)}° · ${extensionText(a)} · arc ${fmt(a.arc_deg, 0)}°`;
}

/// The figures a pronation–supination assessment compares with norms.
export function pronationFigures(a) {
  return [["Maximum pronation", a.max_pronation_deg, a.pronation_vs_normal],
    ["Maximum supination", a.max_supination_deg, a.supination_vs_normal],
    ["Arc (pronation to supination)", a.arc_deg, a.arc_vs_normal]];
}

/// An assessment's repetitions in time order, each with its kind:
/// [["flexion" | "pronation" | "supination", repetition]].
export function assessmentTurns(a) {
  if (!isPronation(a)) return a.repetitions.map((r) => ["flexion", r]);
  return [...a.pronations.map((r) => ["pronation", r]), ...a.supinations.map((r) => ["supination", r])]
    .sort((x, y) => x[1].peak_t - y[1].peak_t);
}

/// A stored exercise's counts (they exist once the recording stopped).
export function exerciseCounts(x) {
  if (x.repetitions === undefined) return "not counted (the recording did not stop normally)";
  return `${count(x.repetitions, "repetition")} held (goal ${x.target.goal_reps})` +
    (x.attempts_not_held ? `, ${x.attempts_not_held} not held long enough` : "") +
    (x.best_deg != null ? `; highest ${fmt(x.best_deg, 0)}°` : "");
}

/// The zone the browser shows times in, said beside them: stored times are
/// UTC (RFC 3339), people read their own clock's.
export const TIME_ZONE = Intl.DateTimeFormat().resolvedOptions().timeZone || "local time";

/// A stored time in the browser's zone ("–" for none); `dateStyle` "long"
/// on paper, "medium" on screen.
export function localTime(iso, withTime = true, dateStyle = "medium") {
  if (!iso) return "–";
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  return withTime ? d.toLocaleString([], { dateStyle, timeStyle: "short" }) : d.toLocaleDateString([], { dateStyle: "medium" });
}

// The labels of the server's vocabularies (GET /api/definitions gives the
// values; a value with no label here is shown as it is).
const LABELS = {
  sexes: { unspecified: "not recorded" },
  algorithms: { gonio: "Gonio (default)", madgwick: "Madgwick", complementary: "Complementary", ekf: "EKF" },
  methods: { flexion: "Flexion (anatomical, drift-free)", total: "Total (thesis)", pronation: "Pronation–supination (forearm board on the back of the hand)" },
  movements: MOVEMENT,
};
/// How one value of a vocabulary (`sexes`, `sides`, `movements`,
/// `methods`, `algorithms`) is shown.
export const label = (vocabulary, value) => (LABELS[vocabulary] || {})[value] || value;
