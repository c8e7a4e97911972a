// Pronation–supination from the dashboard alone, on a simulated subject
// who does the clinical test (`gonio serve --simulate --simulate-movement
// pronation_supination`: upper arm at the side, elbow at 90°, thumb up, palm
// down and up as far as it goes, the forearm board on the back of the
// hand): the joint angle "Pronation–supination" chosen, the reference pose
// taken with the arm hanging, a guided assessment of the right forearm and
// of the left one, each turn listed as the server finds it; the session's
// figures on its page equal the API's; left and right compared on the
// patient's page; the session's report printed to PDF and read back.
//
// The simulated subject is a right arm: assessed as a left one, its
// rotation is mirrored — what it does as supination reads as the left
// forearm's pronation. The test checks exactly that, which is the sign
// convention at work (pronation positive on both sides, ISB).
//
//   GONIO_BIN=target/debug/gonio node tests/browser/pronation.mjs
import { spawnSync } from "node:child_process";
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { accessible, check, failed, launchBrowser, shot, shotNames, shots, startServer, step } from "./lib.mjs";

const work = mkdtempSync(join(tmpdir(), "gonio-pronation-"));
const server = await startServer(work, ["--simulate-movement", "pronation_supination"]);
const browser = await launchBrowser();
const context = await browser.newContext({ viewport: { width: 1366, height: 900 } });
const page = await context.newPage();
const errors = [];
page.on("pageerror", (e) => errors.push(String(e)));

/// One guided assessment of `side`; returns the session id and the
/// server's assessment of it.
async function assess(side, n) {
  await page.click('nav [data-nav="live"]');
  await page.selectOption("#ga-side", side);
  await page.selectOption("#ga-movement", "pronation_supination");
  await page.fill("#ga-reps", "2");
  await page.click("#ga-begin");
  await page.waitForSelector("#rec:not([hidden])", { timeout: 10000 });
  await page.waitForFunction(() => /Palm (down|up), further|back to thumb up|Turn the palm|Now turn the palm/.test(document.querySelector("#ga-guide").textContent),
    null, { timeout: 150000 });
  check(true, `${side}: the page guides: "${await page.textContent("#ga-guide")}"`);
  if (n === 1) await shot(page, "p1-guided-rotation", "a guided pronation–supination assessment of the right forearm: the prompt and the turns found so far");
  await page.waitForFunction(() => document.querySelector("#ga-guide").textContent.startsWith("Done"), null, { timeout: 200000 });
  const turns = await page.$$eval("#ga-list li", (li) => li.map((x) => x.textContent));
  const kinds = (k) => turns.filter((t) => t.includes(`: ${k} to`)).length;
  check(kinds("pronation") >= 2 && kinds("supination") >= 2 && turns.every((t) => /^Turn \d+: (pronation|supination) to \d+° and back to -?\d+°$/.test(t)),
    `${side}: the turns found live: ${turns.join("; ")}`);
  await page.waitForSelector("#rec", { state: "hidden", timeout: 15000 });
  await page.waitForFunction((s) => document.querySelector("#sv-info").textContent.includes(`${s} forearm, pronation–supination`), side, { timeout: 15000 });
  await page.waitForFunction(() => /maximum pronation \d+° · maximum supination \d+°/.test(document.querySelector("#sv-assessment").textContent), null, { timeout: 15000 });
  const id = Number((await page.evaluate(() => location.hash)).match(/sessions\/(\d+)/)[1]);
  const a = await page.evaluate(async (i) => (await fetch(`/api/sessions/${i}/assessment`)).json(), id);
  const text = await page.textContent("#sv-assessment");
  check(text.includes(`maximum pronation ${Math.round(a.max_pronation_deg)}°`) && text.includes(`maximum supination ${Math.round(a.max_supination_deg)}°`),
    `${side}: the session's page shows the server's figures: "${text}"`);
  // The live list and the saved assessment are the same finder's.
  const livePeaks = turns.filter((t) => t.includes("pronation to")).map((t) => t.match(/to (\d+)°/)[1]);
  const savedPeaks = a.pronations.slice(0, livePeaks.length).map((r) => String(Math.round(r.peak_deg)));
  check(livePeaks.every((p, i) => p === savedPeaks[i]), `${side}: the saved pronations are the live ones (${livePeaks.join(", ")}° live, ${savedPeaks.join(", ")}° saved)`);
  const norms = await page.textContent("#sv-norms");
  check(/Maximum pronation against normal: \d+ % of 80°/.test(norms) && norms.includes("87°"), `${side}: each figure against its norms: "${norms.slice(0, 90)}…"`);
  return { id, a };
}

try {
  await page.goto(`${server.base}/#setup=${server.setupSecret()}`);
  await page.waitForSelector("#gate:not([hidden])");
  await page.fill("#gate-user", "admin");
  await page.fill("#gate-password", "clinic-admin-pass-1");
  await page.click("#gate-submit");
  await page.waitForSelector("#gate", { state: "hidden" });
  await page.waitForFunction(() => [...document.querySelectorAll("#devices tr")].filter((r) => r.textContent.includes("streaming")).length === 3,
    null, { timeout: 20000 });

  // The joint angle for forearm rotation, then the reference pose with the
  // arm hanging (the subject's 40 s rest; if the pose is missed the
  // server says the arm moved, and it is taken at the next rest).
  await page.selectOption("#joint-method", "pronation");
  await page.waitForFunction(() => document.querySelector("#joint-method").value === "pronation");
  await page.selectOption("#reference-seconds", "10");
  let set = false;
  for (let attempt = 1; attempt <= 4 && !set; attempt++) {
    await page.click("#btn-reference");
    await page.waitForFunction(() => !document.querySelector("#btn-reference").disabled, null, { timeout: 30000 });
    set = (await page.textContent("#reference-state")).startsWith("Reference pose: set");
    if (!set) {
      step(`reference pose not taken (attempt ${attempt}: "${await page.textContent("#message")}"); again in 20 s`);
      await page.waitForTimeout(20000);
    }
  }
  check(set, "the reference pose is taken with the arm hanging, for the joint angle Pronation–supination");

  await page.fill("#new-patient", "Rotation patient 002");
  await page.click("#btn-add-patient");
  await page.waitForFunction(() => document.querySelector("#patient").selectedOptions[0].textContent === "Rotation patient 002");

  const right = await assess("right", 1);
  await accessible(page, "a pronation–supination session's page");
  await shot(page, "p2-rotation-session", "the saved pronation–supination session: maximum pronation and supination, each turn, against the AAOS and Zwerus norms");
  const r = right.a;
  check(r.max_pronation_deg > 45 && r.max_pronation_deg < 100 && r.max_supination_deg > 55 && r.max_supination_deg < 110,
    `right: pronation ${r.max_pronation_deg.toFixed(1)}°, supination ${r.max_supination_deg.toFixed(1)}° (the simulated subject turns 60–90° and 70–100°)`);

  // The session's report, printed to PDF and read back.
  const [reportPage] = await Promise.all([context.waitForEvent("page"), page.click("#sv-report")]);
  reportPage.on("pageerror", (e) => errors.push(`report: ${e}`));
  await reportPage.waitForFunction(() => document.body.dataset.ready, null, { timeout: 15000 });
  const figures = await reportPage.$$eval("#r-figures tbody tr", (rows) => rows.map((x) => [...x.cells].map((c) => c.textContent)));
  check(figures.length === 6 && figures[0][0] === "Maximum pronation" && figures[0][1] === `${Math.round(r.max_pronation_deg)}°` &&
    figures[2][0] === "Maximum supination" && figures[4][0].startsWith("Arc"), `the report lists pronation, supination and arc against both norms: ${JSON.stringify(figures.map((f) => f.slice(0, 3)))}`);
  await reportPage.setViewportSize({ width: 900, height: 1200 });
  await accessible(reportPage, "a pronation–supination session's report");
  await shot(reportPage, "p3-rotation-report", "the pronation–supination session's printable report");
  const pdf = join(shots, "rotation-report.pdf");
  await reportPage.emulateMedia({ media: "print" });
  await reportPage.pdf({ path: pdf, format: "A4", printBackground: true });
  const text = spawnSync("pdftotext", ["-layout", pdf, "-"], { encoding: "utf8" });
  check(text.status === 0, `pdftotext reads the report's PDF (${text.stderr || "ok"})`);
  for (const want of ["Forearm rotation — session report", "right forearm", "Rotation patient 002", "pronation–supination", "Maximum pronation", "Maximum supination",
    `${Math.round(r.max_pronation_deg)}°`, `${Math.round(r.max_supination_deg)}°`, "80°", "87°", "Zwerus", "American Academy of Orthopaedic Surgeons"]) {
    check(text.stdout.includes(want), `the PDF's text holds "${want}"`);
  }
  spawnSync("pdftoppm", ["-png", "-r", "60", pdf, join(shots, "rotation-report-page")]);
  await reportPage.close();

  // The other side. The simulated arm is a right one: as a left forearm
  // its supination is pronation and the other way round.
  const left = await assess("left", 2);
  const l = left.a;
  const near = (x, y) => Math.abs(x - y) <= 10;
  check(near(l.max_pronation_deg, r.max_supination_deg) && near(l.max_supination_deg, r.max_pronation_deg),
    `mirrored for the left side: left pronation ${l.max_pronation_deg.toFixed(1)}° ≈ right supination ${r.max_supination_deg.toFixed(1)}°, ` +
    `left supination ${l.max_supination_deg.toFixed(1)}° ≈ right pronation ${r.max_pronation_deg.toFixed(1)}°`);
  await page.waitForFunction(() => document.querySelector("#pv-rotation").textContent.includes("asymmetry"), null, { timeout: 15000 });
  const rot = await page.textContent("#pv-rotation");
  check(/left pronation \d+°, supination \d+°.*right pronation \d+°, supination \d+°.*asymmetry \d+ % in pronation, \d+ % in supination/.test(rot),
    `the patient's page compares the two forearms: "${rot}"`);
  await page.locator("#progress-view").scrollIntoViewIfNeeded();
  await shot(page, "p4-rotation-left-right", "the patient's page after both forearms were assessed: pronation and supination each side, their asymmetry");
  check(errors.length === 0, `no script errors (${errors.join("; ")})`);
  step(`all checks passed; screenshots in ${shots}:`);
  for (const s of shotNames) console.log(`  ${s}`);
} catch (e) {
  await shot(page, "p-failure", "the page when the pronation test failed").catch(() => {});
  await failed(e, { log: server.log(), page, probes: ["#message", "#reference-state", "#ga-guide", "#ga-list", "#sv-info", "#sv-assessment"] });
} finally {
  await browser.close();
  server.proc.kill("SIGINT");
  rmSync(work, { recursive: true, force: true });
}
