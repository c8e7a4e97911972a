// What the browser tests share: a `gonio serve --simulate` on a free port
// and a fresh database, Debian's Chromium, checks that print as they pass,
// screenshots, the accessibility engine, and the layout probes (horizontal
// overflow; a message next to the field it is about).
import { spawn } from "node:child_process";
import { mkdirSync, readFileSync } from "node:fs";
import { createServer } from "node:net";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

export const bin = resolve(process.env.GONIO_BIN || "target/debug/gonio");
export const shots = resolve(process.env.SCREENSHOTS || "target/screenshots");
mkdirSync(shots, { recursive: true });

export const step = (s) => console.log(`[browser] ${new Date().toISOString().slice(11, 19)} ${s}`);
export function check(cond, what) {
  if (!cond) throw new Error(`check failed: ${what}`);
  step(`ok: ${what}`);
}

/// A failed script's report: the server's output, what the page showed at
/// `probes` (selectors), and the failure itself last — CI keeps only the
/// end of a failed test's output, so the reason must come after the log.
export async function failed(e, { log = "", page = null, probes = [] } = {}) {
  // widths.mjs prints each width's server log where it fails and passes none.
  if (log) console.error(`[browser] server output (last 3000 characters):\n${log.slice(-3000)}`);
  for (const sel of probes) {
    const text = page ? await page.textContent(sel, { timeout: 1000 }).catch((x) => `(unreadable: ${x.message.split("\n")[0]})`) : "(no page)";
    console.error(`[browser] the page's ${sel}: ${JSON.stringify(text)}`);
  }
  console.error(`[browser] FAILED at ${new Date().toISOString().slice(11, 19)}: ${e.stack || e}`);
  process.exitCode = 1;
}

const freePort = () => new Promise((res) => {
  const s = createServer();
  s.listen(0, "127.0.0.1", () => { const p = s.address().port; s.close(() => res(p)); });
});

let databases = 0;
/// A fresh database: a SQLite file in `dir`, or a new database on the test
/// PostgreSQL server when GONIO_TEST_DATABASE_URL names one (as the Rust
/// tests do, server/tests/common).
export function freshDatabase(dir) {
  const pg = process.env.GONIO_TEST_DATABASE_URL;
  if (!pg) return join(dir, "gonio.db");
  return `${pg.replace(/\/$/, "")}/gonio_browser_${process.pid}_${databases++}_${Date.now()}`;
}

/// `gonio serve --simulate` (and `extra` arguments) on a fresh database
/// (see `freshDatabase`), up and answering; `log()` is what it printed so far.
export async function startServer(dir, extra = []) {
  const port = await freePort();
  const base = `http://127.0.0.1:${port}`;
  const db = freshDatabase(dir);
  step(`starting ${bin} serve --simulate on ${base}, database ${db.replace(/:[^:@/]*@/, ":***@")}`);
  const proc = spawn(bin, ["serve", "--simulate", ...extra, "--bind", `127.0.0.1:${port}`, "--db", db], {
    stdio: ["ignore", "pipe", "pipe"],
  });
  let log = "";
  proc.stdout.on("data", (d) => (log += d));
  proc.stderr.on("data", (d) => (log += d));
  for (let i = 0; ; i++) {
    try { if ((await fetch(`${base}/api/health`)).ok) break; } catch {}
    if (i > 100) throw new Error(`server did not come up:\n${log}`);
    await new Promise((r) => setTimeout(r, 200));
  }
  return { base, proc, log: () => log, setupSecret: () => (log.match(/http:\/\/\S+\/#setup=([0-9a-f]{64})/) || [])[1] };
}

export function launchBrowser() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    args: ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-background-networking", "--no-first-run"],
  });
}

// axe-core (npm, MPL-2.0) run inside the page: no serious or critical
// accessibility violation in any view a test passes through.
const axeSource = readFileSync(join(dirname(fileURLToPath(import.meta.url)), "node_modules/axe-core/axe.min.js"), "utf8");
export async function accessible(p, where) {
  // Evaluated through the debugging protocol, which the page's Content-
  // Security-Policy does not govern (a script tag would be refused, rightly).
  if (!(await p.evaluate(() => typeof window.axe !== "undefined"))) await p.evaluate(axeSource);
  const found = await p.evaluate(async () => {
    const r = await window.axe.run(document, { resultTypes: ["violations"] });
    return r.violations.filter((v) => v.impact === "serious" || v.impact === "critical")
      .map((v) => `${v.id} (${v.impact}): ${v.nodes.slice(0, 3).map((n) => n.target.join(" ")).join(", ")}`);
  });
  check(found.length === 0, `no serious or critical accessibility violations (axe-core) in ${where}${found.length ? `: ${found.join("; ")}` : ""}`);
}

export const shotNames = [];
export async function shot(page, name, what) {
  const file = join(shots, `${name}.png`);
  await page.screenshot({ path: file, fullPage: true });
  shotNames.push(`${name}.png — ${what}`);
  step(`screenshot ${name}.png`);
}

/// No horizontal scrolling: the page is no wider than the window. What
/// sticks out is named (innermost last) to say where to look.
export async function fitsWidth(page, where) {
  const [wide, culprits] = await page.evaluate(() => {
    const out = [...document.querySelectorAll("main *, header *")].filter((e) => e.getBoundingClientRect().right > window.innerWidth + 1)
      .filter((e) => e.offsetParent !== null).slice(-4).map((e) => `${e.tagName.toLowerCase()}${e.id ? "#" + e.id : ""}.${[...e.classList].join(".")} (${Math.round(e.getBoundingClientRect().right)} px)`);
    return [document.documentElement.scrollWidth - window.innerWidth, out];
  });
  check(wide <= 0, `no horizontal scrolling ${where} (overflow ${wide} px${wide > 0 ? `: ${culprits.join(", ")}` : ""})`);
}

/// A message is shown next to the field or button it is about: both
/// visible, in the same card, at most `gap` px apart (top to bottom), the
/// message holding `pattern`. Returns the message.
export async function saidNextTo(page, message, field, pattern, what, gap = 160) {
  await page.waitForFunction(([m, re]) => new RegExp(re).test(document.querySelector(m).textContent), [message, pattern.source], { timeout: 15000 });
  // A view is shown on `hashchange`, a task after the click that changes
  // the address: a message kept from before can hold its text while its
  // view is still hidden (a CI run under load once measured it there).
  // Wait for both to be shown; if they never are, the check below says so.
  await page.waitForFunction(([m, f]) => document.querySelector(m).offsetParent !== null && document.querySelector(f).offsetParent !== null,
    [message, field], { timeout: 5000 }).catch(() => {});
  const [text, apart, sameCard, shown] = await page.evaluate(([m, f]) => {
    const a = document.querySelector(m), b = document.querySelector(f);
    const ra = a.getBoundingClientRect(), rb = b.getBoundingClientRect();
    const apart = Math.max(0, ra.top - rb.bottom, rb.top - ra.bottom);
    const card = (e) => e.closest("section, form, .gate-card");
    return [a.textContent, Math.round(apart), card(a) === card(b), a.offsetParent !== null && b.offsetParent !== null];
  }, [message, field]);
  check(shown && sameCard && apart <= gap,
    `${what}: "${text.slice(0, 90)}" shows next to ${field} (${apart} px from it, same card: ${sameCard}, visible: ${shown})`);
  return text;
}
