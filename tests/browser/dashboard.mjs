// The dashboard end to end, as a therapist uses it, in Debian's Chromium:
// `gonio serve --simulate` on a fresh database, the first-run setup with
// the secret from the server's console, the virtual boards and
// encoder connected, gyroscope calibration, relative calibration, a
// recording with the angle moving on the plot, stop, the session's page,
// validation, an export downloaded, the patient's range of motion, a
// board unplugged and back, a reload mid-recording, a tablet and the
// keyboard, two browsers and the API editing one session at once, logout
// and a wrong password. Screenshots go to $SCREENSHOTS (printed at the end).
//
//   GONIO_BIN=target/debug/gonio node tests/browser/dashboard.mjs
import { spawnSync } from "node:child_process";
import { mkdtempSync, readFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { accessible, check, failed, fitsWidth, launchBrowser, shot, shotNames, shots, startServer, step } from "./lib.mjs";

const work = mkdtempSync(join(tmpdir(), "gonio-browser-"));
const srv = await startServer(work);
const { base, proc: server } = srv;

let browser, page;
try {
  browser = await launchBrowser();
  const context = await browser.newContext({ viewport: { width: 1366, height: 900 }, acceptDownloads: true });
  page = await context.newPage();
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  // The repetitions the server finds as it records, read off the live feed
  // (every WebSocket the page opens, across reloads).
  let repetitionsSeen = 0;
  page.on("websocket", (ws) => ws.on("framereceived", (f) => {
    if (typeof f.payload === "string" && f.payload.includes('"type":"repetition"')) repetitionsSeen++;
  }));

  // First run: no account exists; the server printed a one-time link.
  const secret = srv.setupSecret();
  check(secret, "the server printed the first-run setup link on its console");
  const fav = await fetch(`${base}/favicon.ico`);
  check(fav.ok && (fav.headers.get("content-type") || "").includes("svg"), `/favicon.ico answers with the icon (${fav.status})`);
  const plain = await fetch(`${base}/api/patients`);
  check(plain.status === 401, `no data without a login (GET /api/patients: ${plain.status})`);
  await page.goto(`${base}/#setup=${secret}`);
  await page.waitForSelector("#gate:not([hidden])");
  check((await page.textContent("#gate-title")) === "Set up Gonio", "the dashboard asks for the first (admin) account");
  check((await page.inputValue("#gate-token")) === secret, "the setup secret is taken from the link");
  await page.fill("#gate-user", "admin");
  await page.fill("#gate-password", "short");
  await page.click("#gate-submit");
  await page.waitForFunction(() => document.querySelector("#gate-error").textContent.includes("at least 10"));
  check(true, "a too-short password is refused with the reason");
  await page.fill("#gate-password", "clinic-admin-pass-1");
  await shot(page, "00-first-run-setup", "first run: the one-time setup secret from the console creates the admin account");
  await accessible(page, "the first-run setup");
  await page.click("#gate-submit");
  await page.waitForSelector("#gate", { state: "hidden" });
  check((await page.textContent("#who")) === "admin (admin)", "logged in as the new admin");
  check(!(await page.$eval("#admin-view", (e) => e.hidden)), "an admin sees the accounts and the audit log");

  // Devices: the three virtual devices connect and identify themselves.
  await page.waitForFunction(() => document.querySelectorAll("#devices tr").length === 3, null, { timeout: 20000 });
  await page.waitForFunction(() => [...document.querySelectorAll("#devices tr")].every((r) => r.textContent.includes("streaming")), null, { timeout: 20000 });
  const roles = await page.$$eval("#devices select", (s) => s.map((x) => x.value).sort());
  check(JSON.stringify(roles) === JSON.stringify(["encoder", "forearm", "upper_arm"]), `roles assigned: ${roles}`);
  // The live feed's socket opens on its own schedule: on a loaded machine
  // it may not be up yet the moment the devices are.
  await page.waitForFunction(() => document.querySelector("#conn").textContent === "live", null, { timeout: 20000 });
  check((await page.textContent("#conn")) === "live", "the live connection is up");
  await shot(page, "01-devices-streaming", "the three virtual devices streaming, roles assigned, live preview running");
  await accessible(page, "the live view");

  // Gyroscope calibration of both boards, at rest (the simulated subject
  // rests for the first 40 s).
  const calButtons = await page.$$("#devices button[data-cal]");
  check(calButtons.length === 2, "two IMU boards offer a gyroscope calibration");
  for (const b of calButtons) await b.click();
  await page.waitForFunction(() => document.querySelectorAll("#devices td").length > 0 &&
    [...document.querySelectorAll("#devices tr")].filter((r) => r.textContent.includes("ok, noise")).length === 2, null, { timeout: 20000 });
  check(true, "both gyroscope calibrations report ok with their noise");

  // Relative calibration with its countdown; the calibration state says
  // whether the reference pose is set, before and after.
  check((await page.textContent("#reference-state")).startsWith("Reference pose: not set"), "before it the page says the reference pose is not set");
  await page.selectOption("#reference-seconds", "10");
  // Told to wait if the arm moves; it is still, so the pose is the period's.
  await page.selectOption("#reference-if-moving", "wait");
  await page.click("#btn-reference");
  await page.waitForFunction(() => /Keep the arm still and fully extended… \d+ s/.test(document.querySelector("#guidance").textContent), null, { timeout: 5000 });
  await page.waitForFunction(() => Number(document.querySelector("#reference-progress").value) > 2, null, { timeout: 8000 });
  await shot(page, "02-relative-calibration", "relative calibration: the 'keep still' countdown and its progress bar");
  await page.waitForFunction(() => document.querySelector("#message").textContent.includes("Reference pose set"), null, { timeout: 20000 });
  check((await page.textContent("#message")).includes("the pose just held"), "a still period's pose is the one just held, whatever was asked for a moving arm");
  await page.waitForFunction(() => document.querySelector("#reference-state").textContent.startsWith("Reference pose: set"), null, { timeout: 5000 });
  check(true, "the reference pose is set, and the calibration state says so");

  // Start with no patient chosen asks first; declining records nothing.
  let asked = "";
  page.once("dialog", (d) => { asked = d.message(); d.dismiss(); });
  await page.click("#btn-start");
  await page.waitForTimeout(500);
  check(asked.includes("No patient is chosen") && (await page.$eval("#rec", (e) => e.hidden)), `Start without a patient asks first: "${asked}"`);

  // An error shows next to the form it is about, and goes with success.
  await page.click("#btn-add-patient");
  check((await page.textContent("#patient-error")).includes("Type a name"), "adding a patient with no name says so next to the form");

  // A patient as a clinic records them, and a recording of the left elbow.
  await page.fill("#new-patient", "Test patient 001");
  await page.click("#np-details summary");
  await page.fill("#np-code", "MRN-7781");
  await page.fill("#np-dob", "1958-11-02");
  await page.selectOption("#np-sex", "female");
  await page.selectOption("#np-side", "left");
  await page.fill("#np-diagnosis", "stiff elbow after a radial head fracture");
  await page.click("#btn-add-patient");
  await page.waitForFunction(() => document.querySelector("#patient").selectedOptions[0].textContent === "Test patient 001");
  check((await page.textContent("#patient-error")) === "", "the error is gone once the patient is added");
  const pinfo = await page.textContent("#patient-info");
  check(pinfo.includes("MRN-7781") && pinfo.includes("affected side left") && pinfo.includes("radial head"),
    `the chosen patient's record is shown: "${pinfo}"`);
  check((await page.inputValue("#side")) === "left", "the side to measure is preset to the affected one");
  await page.selectOption("#movement", "flexion_extension");
  // An exercise counted during the recording: reach 60°, hold 0.5 s, 3 times.
  await page.check("#ex-on");
  await page.fill("#ex-target", "60");
  await page.fill("#ex-band", "5");
  await page.fill("#ex-hold", "0.5");
  await page.fill("#ex-goal", "3");
  await page.selectOption("#configuration", "P1");
  await page.fill("#notes", "browser test");
  await page.click("#btn-start");
  await page.waitForSelector("#rec:not([hidden])", { timeout: 10000 });
  check(true, "recording started");

  // The subject starts moving after the rest: the angle climbs on the plot.
  // The uncertainty is read in the same frame as the trusted angle. A value
  // becomes trusted at ≤ 3° and stays so up to 4° (LOSE_TRUST_DEG in
  // server/src/pipeline/flexion/mod.rs), so a trusted value shows at most 4°.
  const spread = await (await page.waitForFunction(() => !document.querySelector("#angle").classList.contains("provisional") &&
    Number(document.querySelector("#angle").textContent) > 40 && document.querySelector("#uncertainty").textContent,
  null, { timeout: 90000 })).jsonValue();
  step("the angle is trusted and above 40°");
  check(/^ ± \d+\.\d°$/.test(spread) && Number(spread.replace(/[^\d.]/g, "")) <= 4,
    `the trusted angle shows its uncertainty, at most 4° ("${spread}")`);
  await page.waitForTimeout(4000);
  const plotted = await page.evaluate(() => {
    const c = document.querySelector("#plot-angle canvas");
    const g = c.getContext("2d");
    const d = g.getImageData(0, 0, c.width, c.height).data;
    let blue = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i + 2] > 150 && d[i] < 80 && d[i + 1] < 140) blue++;
    return blue;
  });
  check(plotted > 200, `the angle is drawn on the live plot (${plotted} px of its colour)`);
  // The exercise's counter: the server counts, the page shows and cues.
  await page.waitForFunction(() => Number(document.querySelector("#ex-reps").textContent) >= 1, null, { timeout: 30000 });
  check(!(await page.$eval("#ex-live", (e) => e.hidden)), `the exercise counter shows ${await page.textContent("#ex-counter")}`);
  const counterPx = await page.$eval("#ex-counter", (e) => parseFloat(getComputedStyle(e).fontSize));
  check(counterPx >= 64, `the counter is large enough to read from 2 m (${counterPx} px)`);
  await page.waitForFunction(() => document.querySelector("#angle").classList.contains("in-band"), null, { timeout: 20000 });
  check(true, "the angle turns green in the target band");
  check(Number(await page.$eval("#ex-counter", (e) => e.dataset.cues || 0)) >= 1, "a sound cue was played for the repetition");
  await page.click("#ex-fullscreen");
  check(await page.$eval("#btn-start", (e) => e.offsetParent === null), "the patient view hides the therapist's controls");
  await shot(page, "12-patient-view", "the patient's view during an exercise: the angle (green in the band) and the repetition counter, large");
  await page.click("#ex-fullscreen");
  await shot(page, "03-recording-live", "recording: the flexion angle moving on the live plot with the encoder, the large read-out and the range of motion");

  // A reload mid-recording: the server kept recording, the page shows it.
  await page.reload();
  await page.waitForSelector("#rec:not([hidden])", { timeout: 10000 });
  check(true, "after a reload the page shows the recording still running");

  // A board drops out mid-session (SIGUSR1 unplugs the simulated forearm
  // board): the alert says which and what to do; plugging it back clears it.
  server.kill("SIGUSR1");
  await page.waitForSelector("#alert:not([hidden])", { timeout: 10000 });
  const alertText = await page.textContent("#alert");
  check(alertText.includes("forearm") && alertText.includes("cable") && alertText.includes("recording goes on"),
    `the alert names the board and the remedy: "${alertText.slice(0, 100)}…"`);
  await shot(page, "04-device-dropped", "the forearm board unplugged during a recording: the alert says which board and what to do; the recording goes on");
  server.kill("SIGUSR1");
  await page.waitForFunction(() => document.querySelector("#alert").hidden, null, { timeout: 20000 });
  check(true, "the board reconnects by itself and the alert clears");
  await page.waitForFunction(() => [...document.querySelectorAll("#devices tr")].every((r) => r.textContent.includes("streaming") && r.textContent.includes("Hz")), null, { timeout: 15000 });
  check(true, "all three devices stream again, with their rates");
  // The replugged board's filter started afresh: the angle is untrusted
  // until the new fit is checked against what the gyroscopes carried, and
  // the page says so (not "learning the axis" as at the start).
  const restartText = await (await page.waitForFunction(() => {
    const t = document.querySelector("#trust");
    return !t.hidden && t.textContent.startsWith("A board restarted") && t.textContent;
  }, null, { timeout: 10000 })).jsonValue();
  check(restartText.includes("keep flexing"), `after the replug the page says why the angle is grey: "${restartText.slice(0, 70)}…"`);
  // Until the angle is trusted again after the replug, and then a couple of
  // repetitions more, for the session's assessment to have whole ones.
  await page.waitForFunction(() => !document.querySelector("#angle").classList.contains("provisional"), null, { timeout: 60000 });
  // A whole repetition for the session's assessment to find: the server's
  // own repetition finder, which runs live on every recorded angle (the
  // same finder the assessment runs on the stored ones), says so on the
  // live feed. (Judging it from the shown angle — trusted from below 15°
  // up past 90° and back — once let a CI run stop where the finder had
  // none: its trusted stretch began at 16°, and a repetition's first end
  // must be within 10° of its last, which was 1°.)
  const until = Date.now() + 120000;
  while (repetitionsSeen === 0 && Date.now() < until) await page.waitForTimeout(200);
  check(repetitionsSeen >= 1, `the server found a whole repetition in the trusted angles (${repetitionsSeen} on the live feed)`);

  // Stop and save: the session opens with its plot.
  await page.click("#btn-stop");
  await page.waitForSelector("#session-view:not([hidden])", { timeout: 15000 });
  await page.waitForFunction(() => document.querySelector("#sv-info").textContent.includes("range of motion"), null, { timeout: 15000 });
  const info = await page.textContent("#sv-info");
  check(/range of motion \d+°/.test(info), `the session page shows its range of motion: ${info}`);
  // The session has its own address, in the records view: the live view's
  // readout is not on the page meanwhile.
  const address = await page.evaluate(() => location.hash);
  const svId = (await page.textContent("#sv-id")).slice(1);
  check(address === `#/sessions/${svId}` && !(await page.isVisible("#readout")) &&
    (await page.getAttribute('nav [data-nav="records"]', "aria-current")) === "page",
    `the saved session opens at its own address (${address}), in the records view`);
  // The assessment: the repetitions the simulated subject made while the
  // angle was trusted, each with a peak, and the norms with their source.
  await page.waitForFunction(() => document.querySelector("#sv-assessment").textContent !== "", null, { timeout: 15000 });
  const assessed = await page.textContent("#sv-assessment");
  const repRows = await page.$$eval("#sv-reps tr", (rows) => rows.map((r) => Number(r.cells[2].textContent)));
  check(/^\d+ repetitions? · maximum flexion \d+°/.test(assessed) && repRows.length >= 1 && repRows.every((p) => p > 40),
    `the session's assessment: "${assessed}", peaks ${repRows.join(", ")}°`);
  check((await page.textContent("#sv-norms")).includes("American Academy of Orthopaedic Surgeons"), "the norms name their source");
  const listed = await page.textContent("#sessions tr:first-child td:nth-child(6)");
  check(/^\d+°$/.test(listed), `the sessions list shows the range of motion kept with the session: ${listed}`);
  await page.click("#sv-validate");
  await page.waitForFunction(() => [...document.querySelectorAll("#sv-results tr")].some((r) => r.textContent.startsWith("session")), null, { timeout: 30000 });
  const rmse = await page.$$eval("#sv-results tr", (rows) => {
    const r = rows.find((x) => x.cells[0].textContent === "session");
    return Number(r.cells[3].textContent);
  });
  // The forearm board was unplugged and plugged back mid-recording: the
  // angles trusted after it must still follow the encoder.
  check(rmse < 5, `validation against the encoder: session RMSE ${rmse}° (< 5°, through the replug)`);
  await shot(page, "05-session-view", "the saved session: its angle and encoder over the whole recording, range of motion, validation figures, exports");
  await accessible(page, "the records view with a session open");

  check((await page.textContent("#sv-info")).includes("left elbow, flexion–extension"), "the session says which side and movement it measured");
  const exText = await page.textContent("#sv-exercise");
  const exMatch = exText.match(/: (\d+ repetitions?) held \(goal 3\)/);
  check(exMatch && parseInt(exMatch[1], 10) >= 1, `the session keeps its exercise's counts: "${exText}"`);

  // The session's report: a page of its own, printed to PDF by the
  // browser (what "Print or save as PDF" gives), read back as text.
  const [reportPage] = await Promise.all([context.waitForEvent("page"), page.click("#sv-report")]);
  reportPage.on("pageerror", (e) => errors.push(`report: ${e}`));
  await reportPage.waitForFunction(() => document.body.dataset.ready, null, { timeout: 15000 });
  check((await reportPage.evaluate(() => document.body.dataset.ready)) === "true",
    `the session report renders (${(await reportPage.textContent("main")).slice(0, 120)})`);
  const summaryLine = await reportPage.textContent("#r-summary");
  const head = (line) => line.split(" · ").slice(0, 4).join(" · ");
  check(head(summaryLine) === head(assessed), `the report's figures are the session page's: "${summaryLine}"`);
  const figures = await reportPage.$$eval("#r-figures tbody tr", (rows) => rows.map((r) => [...r.cells].map((c) => c.textContent)));
  check(figures.length === 5 && /^\d+°$/.test(figures[0][1]) && figures[0][2].startsWith("150°") && figures[1][2].startsWith("146°"),
    `the report lists maximum flexion, extension and arc against both norms: ${JSON.stringify(figures[0])}`);
  await reportPage.setViewportSize({ width: 900, height: 1200 });
  await accessible(reportPage, "the session report");
  await shot(reportPage, "10-session-report", "the session's printable report: patient, side and movement, figures against the norms with sources, repetitions, the plot, validation, signature line");
  const pdf = join(shots, "session-report.pdf");
  await reportPage.emulateMedia({ media: "print" });
  await reportPage.pdf({ path: pdf, format: "A4", printBackground: true });
  const text = spawnSync("pdftotext", ["-layout", pdf, "-"], { encoding: "utf8" });
  check(text.status === 0, `pdftotext reads the report's PDF (${text.stderr || "ok"})`);
  const maxFlex = figures[0][1];
  for (const want of ["Test patient 001", "MRN-7781", "female", "radial head fracture", "left", "flexion–extension",
    "Maximum flexion", maxFlex, "150°", "146°", `${exMatch[1]} held (goal 3)`, "American Academy of Orthopaedic Surgeons", "Zwerus", "Therapist", "Validation against the encoder", "RMSE"]) {
    check(text.stdout.includes(want), `the PDF's text holds "${want}"`);
  }
  const pages = (spawnSync("pdfinfo", [pdf], { encoding: "utf8" }).stdout.match(/Pages:\s+(\d+)/) || [])[1];
  check(Number(pages) >= 1 && Number(pages) <= 3, `the session report prints on ${pages} A4 page(s)`);
  spawnSync("pdftoppm", ["-png", "-r", "60", pdf, join(shots, "session-report-page")]);
  await reportPage.close();

  // Download the joint-angle export.
  const [download] = await Promise.all([page.waitForEvent("download"), page.click("#sv-exports a:first-child")]);
  const file = join(work, "joint.csv");
  await download.saveAs(file);
  const lines = readFileSync(file, "utf8").trim().split("\n");
  check(lines[0].startsWith("t") && lines.length > 500, `the joint export downloads (${lines.length} lines, header ${lines[0].slice(0, 40)}…)`);

  // The patient's range of motion across sessions.
  await page.waitForSelector("#progress-view:not([hidden])");
  await page.waitForFunction(() => document.querySelectorAll("#progress tr .bar").length >= 1, null, { timeout: 10000 });
  check(true, "the patient's progress lists the session with its range of motion");
  await page.locator("#progress-view").scrollIntoViewIfNeeded();
  await shot(page, "06-progress", "the patient's range of motion across sessions");
  const [progressReport] = await Promise.all([context.waitForEvent("page"), page.click("#pv-report")]);
  progressReport.on("pageerror", (e) => errors.push(`progress report: ${e}`));
  await progressReport.waitForFunction(() => document.body.dataset.ready === "true", null, { timeout: 15000 });
  const rows = await progressReport.$$eval("#r-sessions tbody tr", (r) => r.map((x) => [...x.cells].map((c) => c.textContent)));
  check(rows.length === 1 && rows[0][1] === "left" && rows[0][3] === figures[0][1],
    `the progress report lists the session with its side and maximum flexion: ${JSON.stringify(rows[0])}`);
  check((await progressReport.textContent("#r-asymmetry")).includes("Both sides need"), "with one side measured it says what a comparison needs");
  await progressReport.setViewportSize({ width: 900, height: 1200 });
  await accessible(progressReport, "the progress report");
  await shot(progressReport, "11-progress-report", "the patient's printable progress report: record, progress chart, sessions with their figures");
  await progressReport.close();

  // Two browsers and the API edit the same session's notes at once. The
  // admin adds a therapist account; the therapist logs in in a second
  // browser and opens the same session.
  const sessionId = (await page.textContent("#sv-id")).slice(1);
  await page.click('nav [data-nav="account"]');
  await page.fill("#nu-name", "therapist2");
  await page.fill("#nu-password", "therapist-pass-22");
  await page.selectOption("#nu-role", "therapist");
  await page.click("#btn-add-user");
  await page.waitForFunction(() => document.querySelector("#users").textContent.includes("therapist2"));
  check(true, "the admin created a therapist account from the dashboard");
  const context2 = await browser.newContext({ viewport: { width: 1366, height: 900 } });
  const page2 = await context2.newPage();
  page2.on("pageerror", (e) => errors.push(`second browser: ${e}`));
  await page2.goto(base);
  await page2.waitForSelector("#gate:not([hidden])");
  check((await page2.textContent("#gate-title")) === "Log in to Gonio", "a second browser gets the login, not the data");
  await page2.fill("#gate-user", "therapist2");
  await page2.fill("#gate-password", "therapist-pass-22");
  await page2.click("#gate-submit");
  await page2.waitForSelector("#gate", { state: "hidden" });
  check(await page2.$eval("#admin-view", (e) => e.hidden), "a therapist does not see the administration");
  check(await page2.isVisible("#btn-start") && !(await page2.isVisible("#sessions")), "after the login the live view shows, the records do not");
  await page2.click('nav [data-nav="records"]');
  await page2.waitForSelector(`#sessions button[data-open="${sessionId}"]`);
  await page2.click(`#sessions button[data-open="${sessionId}"]`);
  await page2.waitForSelector("#session-view:not([hidden])");
  // Browser A: a reload at the session's address opens it again, alone.
  await page.goto(`${base}/#/sessions/${sessionId}`);
  await page.reload();
  await page.waitForSelector("#session-view:not([hidden])");
  await page.waitForFunction((id) => document.querySelector("#sv-id").textContent === `#${id}`, sessionId);
  check(true, `a reload at #/sessions/${sessionId} opens that session`);
  // Browser A saves first; browser B, which loaded the same version, is told.
  await page.fill("#sv-notes", "from browser A");
  await page.click("#sv-save");
  await page.waitForFunction(() => document.querySelector("#sv-said").textContent.includes("saved"));
  await page2.fill("#sv-notes", "from browser B");
  await page2.click("#sv-save");
  await page2.waitForFunction(() => document.querySelector("#sv-said").textContent.includes("Someone else changed"));
  check((await page2.inputValue("#sv-notes")) === "from browser A", "browser B is refused and shown browser A's notes, nothing overwritten");
  // A script edits through the API at the same time as browser B saves again.
  const apiLogin = await fetch(`${base}/api/login`, {
    method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify({ username: "therapist2", password: "therapist-pass-22" }),
  });
  const apiCookie = apiLogin.headers.get("set-cookie").split(";")[0];
  const current = await (await fetch(`${base}/api/sessions/${sessionId}`, { headers: { cookie: apiCookie } })).json();
  const [apiPut] = await Promise.all([
    fetch(`${base}/api/sessions/${sessionId}`, {
      method: "PUT", headers: { "content-type": "application/json", cookie: apiCookie }, body: JSON.stringify({ notes: "from the API", version: current.version }),
    }),
    (async () => { await page2.fill("#sv-notes", "from browser B, again"); await page2.click("#sv-save"); })(),
  ]);
  await page2.waitForFunction(() => /saved|Someone else changed/.test(document.querySelector("#sv-said").textContent) &&
    !document.querySelector("#sv-said").textContent.includes("their notes are shown now. Yours were: “from browser B”"));
  const finalNotes = (await (await fetch(`${base}/api/sessions/${sessionId}`, { headers: { cookie: apiCookie } })).json()).notes;
  const bMessage = await page2.textContent("#sv-said");
  const bWon = bMessage.includes("saved");
  check((apiPut.status === 200) !== bWon && finalNotes === (bWon ? "from browser B, again" : "from the API"),
    `browser B and the API saved at once: exactly one won (API ${apiPut.status}, browser B "${bMessage.slice(0, 40)}…", stored "${finalNotes}")`);
  await page2.locator("#session-view").scrollIntoViewIfNeeded();
  await shot(page2, "08-edit-conflict", "a second browser saving notes someone else changed meanwhile: refused, the other's notes shown");
  await context2.close();

  // Keyboard: Tab reaches the controls and Enter presses a button.
  await page.goto(base);
  await page.keyboard.press("Tab");
  check((await page.evaluate(() => document.activeElement.className)) === "skip", "the first Tab lands on the skip link");
  await page.keyboard.press("Enter");
  let reached = false;
  for (let i = 0; i < 12 && !reached; i++) {
    await page.keyboard.press("Tab");
    reached = await page.evaluate(() => document.activeElement.id === "btn-add-patient");
  }
  check(reached, "the keyboard reaches the patient controls");

  // A tablet in portrait: one column, nothing wider than the screen.
  await page.setViewportSize({ width: 820, height: 1180 });
  await page.waitForTimeout(500);
  await fitsWidth(page, "on a tablet");
  const startBottom = (await page.locator("#btn-start").boundingBox()).y + (await page.locator("#btn-start").boundingBox()).height;
  check(startBottom <= 1180, `on a tablet in portrait Start is on the first screen (its bottom at ${Math.round(startBottom)} px of 1180)`);
  await shot(page, "07-tablet", "the dashboard on a tablet in portrait (820×1180)");

  // Every view at a desktop's, a small laptop's and a tablet's width fits
  // it; then a phone (390×844): tables become lists.
  for (const width of [1440, 1024, 768]) {
    await page.setViewportSize({ width, height: 900 });
    for (const hash of ["#/live", `#/sessions/${sessionId}`, "#/account"]) {
      await page.evaluate((h) => { location.hash = h; }, hash);
      await page.waitForTimeout(300);
      await fitsWidth(page, `at ${width} px wide at ${hash}`);
    }
  }
  await page.setViewportSize({ width: 390, height: 844 });
  for (const [hash, name, what] of [
    ["#/live", "15-phone-live", "the live view on a phone (390×844): the angle, then the patient and Start"],
    [`#/sessions/${sessionId}`, "16-phone-session", "the records view on a phone: the sessions list as cards, the open session"],
    ["#/account", "17-phone-account", "the account view on a phone: tokens, accounts and the audit log as lists"],
  ]) {
    await page.evaluate((h) => { location.hash = h; }, hash);
    if (hash.startsWith("#/sessions")) await page.waitForSelector("#session-view:not([hidden])");
    await page.waitForTimeout(500);
    await fitsWidth(page, `on a phone at ${hash}`);
    await shot(page, name, what);
  }
  await page.evaluate(() => { location.hash = "#/live"; });

  // The audit log shows who did what to the patient.
  await page.setViewportSize({ width: 1366, height: 900 });
  await page.click('nav [data-nav="account"]');
  await accessible(page, "the account view (an admin's)");
  // The account view's errors show under the form they concern, in words,
  // not in the page's message line; a success replaces them.
  const messageBefore = await page.textContent("#message");
  await page.fill("#token-name", "");
  await page.click("#btn-token");
  check((await page.textContent("#token-said")).startsWith("Give the token a name"), "a token without a name says so under the token form");
  await page.fill("#token-name", "nightly export");
  await page.click("#btn-token");
  await page.waitForFunction(() => document.querySelector("#token-said").textContent.startsWith("Token “nightly export” created"));
  check(!(await page.getAttribute("#token-said", "class")).includes("bad"), "and the error is replaced once a token is created");
  await page.fill("#pw-current", "not my password");
  await page.fill("#pw-new", "another-long-pass-1");
  await page.click("#btn-password");
  await page.waitForFunction(() => document.querySelector("#pw-said").textContent !== "");
  const pwSaid = await page.textContent("#pw-said");
  check(/password/i.test(pwSaid) && !/^error \d/.test(pwSaid), `a wrong current password is refused under the password form: "${pwSaid}"`);
  await page.fill("#nu-name", "short-pass");
  await page.fill("#nu-password", "short");
  await page.click("#btn-add-user");
  await page.waitForFunction(() => document.querySelector("#nu-said").textContent !== "");
  check(/characters|password/i.test(await page.textContent("#nu-said")), `a too-short password for a new account is refused under that form: "${await page.textContent("#nu-said")}"`);
  await page.fill("#audit-patient", "twelve");
  await page.click("#btn-audit");
  check((await page.textContent("#audit-said")).includes("is a number"), "an audit filter that is not a patient id says so under it");
  await page.fill("#audit-patient", "");
  check((await page.textContent("#message")) === messageBefore, "none of them went to the page's message line");
  // A request the server never answers (the connection refused): said at
  // the top of whatever view is shown, and gone once the server answers.
  await page.route("**/api/audit**", (r) => r.abort("connectionrefused"));
  await page.click("#btn-audit");
  // Read while shown: the station list's poll (every 3 s) gets an answer
  // and rightly clears it.
  const notice = await (await page.waitForFunction(() => {
    const n = document.querySelector("#notice");
    return !n.hidden && n.textContent;
  })).jsonValue();
  check(notice.includes("does not answer"), `a server that does not answer is said so in the account view: "${notice.slice(0, 50)}…"`);
  await page.unroute("**/api/audit**");
  // Wait for this click's own answer (the table already holds the log, so
  // its content cannot tell; a CI run under load read the notice before it).
  await Promise.all([page.waitForResponse((r) => r.url().includes("/api/audit")), page.click("#btn-audit")]);
  await page.waitForFunction(() => document.querySelector("#audit").textContent.includes("session.update"));
  const gone = await page.waitForFunction(() => document.querySelector("#notice").hidden, null, { timeout: 5000 })
    .then(() => true, () => false);
  check(gone, "the notice is gone once the server answers again");
  const audit = await page.textContent("#audit");
  check(audit.includes("therapist2") && audit.includes("session.export") && audit.includes("patient.create"),
    "the audit log lists the views, exports and edits with who made them");

  // A guided assessment of the other (right) elbow: the page guides, lists
  // each repetition as the server finds it, stops by itself after the
  // repetitions asked for, and the patient's page compares the two sides.
  await page.click('nav [data-nav="live"]');
  await page.selectOption("#ga-side", "right");
  await page.selectOption("#ga-mode", "active");
  await page.fill("#ga-reps", "2");
  await page.click("#ga-begin");
  await page.waitForSelector("#rec:not([hidden])", { timeout: 10000 });
  await page.waitForFunction(() => /as far as you can|back to full extension/.test(document.querySelector("#ga-guide").textContent), null, { timeout: 60000 });
  check(true, `the page guides: "${await page.textContent("#ga-guide")}"`);
  await shot(page, "13-guided-assessment", "a guided assessment of the right elbow: the prompt, the repetitions found so far");
  await page.waitForFunction(() => document.querySelector("#ga-guide").textContent.startsWith("Done"), null, { timeout: 120000 });
  const guided = await page.$$eval("#ga-list li", (li) => li.map((x) => x.textContent));
  check(guided.length === 2 && guided.every((x) => /^Repetition \d: from -?\d+° to \d+° and back/.test(x)), `the repetitions found live: ${guided.join("; ")}`);
  await page.waitForSelector("#rec", { state: "hidden", timeout: 15000 });
  check(true, "the assessment stopped by itself after the repetitions asked for");
  await page.waitForFunction(() => document.querySelector("#sv-info").textContent.includes("right elbow"), null, { timeout: 15000 });
  await page.waitForFunction(() => document.querySelectorAll("#sv-reps tr").length >= 2, null, { timeout: 15000 });
  const savedPeaks = await page.$$eval("#sv-reps tr", (rows) => rows.map((r) => r.cells[2].textContent));
  const livePeaks = guided.map((x) => x.match(/to (\d+)°/)[1]);
  check(livePeaks.every((p, i) => p === savedPeaks[i]), `the saved session's assessment has the same repetitions (peaks ${livePeaks.join(", ")}° live, ${savedPeaks.join(", ")}° saved)`);
  await page.waitForFunction(() => document.querySelector("#pv-sides").textContent.includes("asymmetry"), null, { timeout: 15000 });
  const sides = await page.textContent("#pv-sides");
  check(/left \d+°.*right \d+°.*asymmetry \d+ % in flexion/.test(sides), `left and right compared: "${sides}"`);
  await page.locator("#progress-view").scrollIntoViewIfNeeded();
  await shot(page, "14-left-right", "the patient's page after both elbows were assessed: left and right maximum flexion and their asymmetry");

  // Reset the calibration: the page says the reference pose is not set and
  // the boards' gyroscopes are not calibrated.
  await page.click('nav [data-nav="live"]');
  page.once("dialog", (d) => d.accept());
  await page.click("#btn-reset-calibration");
  await page.waitForFunction(() => document.querySelector("#reference-state").textContent.startsWith("Reference pose: not set") &&
    [...document.querySelectorAll("#devices tr")].filter((r) => r.textContent.includes("not calibrated")).length === 2, null, { timeout: 10000 });
  check((await page.textContent("#message")).startsWith("Calibration reset"), "a calibration reset forgets the reference pose and both gyroscope calibrations, and says so");

  // Logout ends the login; a wrong password is refused with a reason.
  await page.click("#btn-logout");
  await page.waitForSelector("#gate:not([hidden])");
  const after = await page.evaluate(async () => (await fetch("/api/patients")).status);
  check(after === 401, `after logging out the API refuses (${after})`);
  await page.fill("#gate-user", "admin");
  await page.fill("#gate-password", "not the password");
  await page.click("#gate-submit");
  await page.waitForFunction(() => document.querySelector("#gate-error").textContent.includes("wrong username or password"));
  await shot(page, "09-login", "the login, after logging out, refusing a wrong password");
  await page.fill("#gate-password", "clinic-admin-pass-1");
  await page.click("#gate-submit");
  await page.waitForSelector("#gate", { state: "hidden" });
  check(true, "logged in again with the right password");

  check(errors.length === 0, `no script errors in the page${errors.length ? `: ${errors.join("; ")}` : ""}`);
  console.log(`\n[browser] all checks passed; screenshots in ${shots}:`);
  for (const s of shotNames) console.log(`  ${s}`);
} catch (e) {
  if (page) await page.screenshot({ path: join(shots, "failure.png"), fullPage: true }).catch(() => {});
  if (page) console.error(`[browser] failure screenshot: ${join(shots, "failure.png")}`);
  await failed(e, { log: srv.log(), page, probes: ["#message", "#conn"] });
} finally {
  if (browser) await browser.close();
  server.kill("SIGINT");
  await new Promise((r) => setTimeout(r, 500));
  rmSync(work, { recursive: true, force: true });
}
