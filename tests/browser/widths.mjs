// The dashboard's whole walk at a phone's, a tablet's, a small laptop's and
// a desktop's width (390, 768, 1024, 1440 px), each on a fresh server and
// database: first-run setup → both gyroscope calibrations → the relative
// calibration → a patient → record → Stop (twice) → the session's page →
// an export. At every width: no horizontal scrolling in any view, no
// serious accessibility violation, no page error, and each error case
// (a short password, a patient with no name, a port not typed, Start
// during the calibration or with no patient, a token with no name, a
// wrong password, a too-short new account's password, an audit filter that
// is not a number, a server that does not answer) says so next to the
// field or button it concerns. Screenshots: w<width>-<n>-<view>.png.
//
//   GONIO_BIN=target/debug/gonio node tests/browser/widths.mjs [WIDTH…]
import { mkdtempSync, readFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { accessible, check, failed, fitsWidth, launchBrowser, saidNextTo, shot, shotNames, shots, startServer, step } from "./lib.mjs";

const SIZES = { 390: 844, 768: 1024, 1024: 768, 1440: 900 };
const widths = process.argv.slice(2).map(Number).filter((w) => SIZES[w]);

async function walk(browser, width) {
  const work = mkdtempSync(join(tmpdir(), `gonio-w${width}-`));
  const server = await startServer(work);
  const context = await browser.newContext({ viewport: { width, height: SIZES[width] }, acceptDownloads: true });
  const page = await context.newPage();
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  const at = `at ${width} px`;
  try {
    // First run: the setup secret from the console; a short password is
    // refused under the password field.
    await page.goto(`${server.base}/#setup=${server.setupSecret()}`);
    await page.waitForSelector("#gate:not([hidden])");
    await page.fill("#gate-user", "admin");
    await page.fill("#gate-password", "short");
    await page.click("#gate-submit");
    await saidNextTo(page, "#gate-error", "#gate-password", /at least 10/, `${at}, a too-short password`);
    await page.fill("#gate-password", "clinic-admin-pass-1");
    await page.click("#gate-submit");
    await page.waitForSelector("#gate", { state: "hidden" });

    // The live view: devices, both gyroscopes calibrated at rest.
    await page.waitForFunction(() => [...document.querySelectorAll("#devices tr")].filter((r) => r.textContent.includes("streaming")).length === 3,
      null, { timeout: 20000 });
    await fitsWidth(page, `${at} in the live view`);
    await accessible(page, `the live view ${at}`);
    for (const b of await page.$$("#devices button[data-cal]")) await b.click();
    await page.waitForFunction(() => [...document.querySelectorAll("#devices tr")].filter((r) => r.textContent.includes("ok, noise")).length === 2,
      null, { timeout: 25000 });
    check(true, `${at} both gyroscopes calibrated`);
    await page.click("#btn-connect");
    await saidNextTo(page, "#devices-said", "#btn-connect", /Type the board's port/, `${at}, Connect with no port`);
    await page.click("#btn-add-patient");
    await saidNextTo(page, "#patient-error", "#new-patient", /Type a name/, `${at}, a patient with no name`);

    // The relative calibration; Start meanwhile is refused beside Start,
    // before any question is asked.
    await page.selectOption("#reference-seconds", "10");
    await page.click("#btn-reference");
    await page.waitForFunction(() => /Keep the arm still/.test(document.querySelector("#guidance").textContent));
    let asked = null;
    const onDialog = (d) => { asked = d.message(); d.dismiss(); };
    page.on("dialog", onDialog);
    await page.click("#btn-start");
    await saidNextTo(page, "#start-said", "#btn-start", /relative calibration is running/, `${at}, Start during the relative calibration`);
    check(asked === null && (await page.$eval("#rec", (e) => e.hidden)), `${at} nothing was recorded and nothing asked`);
    await page.waitForFunction(() => document.querySelector("#reference-state").textContent.startsWith("Reference pose: set"), null, { timeout: 25000 });
    // Start with no patient asks first; declining records nothing.
    await page.click("#btn-start");
    await page.waitForTimeout(500);
    check(/No patient is chosen/.test(asked || "") && (await page.$eval("#rec", (e) => e.hidden)), `${at} Start with no patient asks first: "${asked}"`);
    page.off("dialog", onDialog);

    // A patient, a recording, Stop twice.
    await page.fill("#new-patient", `Patient at ${width}`);
    await page.click("#btn-add-patient");
    await page.waitForFunction((n) => document.querySelector("#patient").selectedOptions[0].textContent === n, `Patient at ${width}`);
    check((await page.textContent("#patient-error")) === "", `${at} the patient error is gone once the patient is added`);
    await page.click("#btn-start");
    await page.waitForSelector("#rec:not([hidden])", { timeout: 10000 });
    await shot(page, `w${width}-1-live`, `the live view at ${width}×${SIZES[width]}, recording: the angle, the patient, Start and Stop`);
    await page.waitForTimeout(5000);
    await page.dblclick("#btn-stop");
    // Stop opens the saved session (another view) at once; its outcome is
    // checked next to Stop once back in the live view, below.
    const saved = await (await page.waitForFunction(() => /^Session \d+ saved/.test(document.querySelector("#start-said").textContent) &&
      document.querySelector("#start-said").textContent, null, { timeout: 15000 })).jsonValue();
    await page.waitForSelector("#session-view:not([hidden])", { timeout: 15000 });
    await page.waitForTimeout(1000);
    check((await page.textContent("#start-said")) === saved, `${at} a double click on Stop keeps "${saved}"`);

    // The session's page at its own address, its plot and an export.
    const id = saved.match(/^Session (\d+)/)[1];
    check((await page.evaluate(() => location.hash)) === `#/sessions/${id}`, `${at} the session opens at #/sessions/${id}`);
    await page.waitForFunction(() => document.querySelector("#sv-info").textContent.includes(" · "));
    check(await page.$eval("#plot-session canvas", (c) => c.getBoundingClientRect().width > 0 && c.getBoundingClientRect().right <= window.innerWidth + 1),
      `${at} the session's plot is drawn within the screen`);
    await fitsWidth(page, `${at} on the session's page`);
    await accessible(page, `the session's page ${at}`);
    const [download] = await Promise.all([page.waitForEvent("download"), page.click("#sv-exports a:first-child")]);
    const file = join(work, "joint.csv");
    await download.saveAs(file);
    const lines = readFileSync(file, "utf8").trim().split("\n");
    check(lines[0].startsWith("t") && lines.length > 300, `${at} the joint angles export downloads (${lines.length} lines)`);
    await page.click("#sv-validate");
    await saidNextTo(page, "#sv-validation", "#sv-validate", /Scored|Not scored/, `${at}, validation`, 200);
    await page.click('nav [data-nav="live"]');
    await saidNextTo(page, "#start-said", "#btn-stop", /^Session \d+ saved/, `${at}, Stop's outcome, back in the live view`);
    await page.click('nav [data-nav="records"]');
    await page.waitForSelector("#session-view:not([hidden])");
    await shot(page, `w${width}-2-session`, `the saved session at ${width} px: its plot in seconds from the start, exports, validation`);

    // The account view's errors, each under its form.
    await page.click('nav [data-nav="account"]');
    await page.click("#btn-token");
    await saidNextTo(page, "#token-said", "#btn-token", /Give the token a name/, `${at}, a token with no name`);
    await page.fill("#pw-current", "not my password");
    await page.fill("#pw-new", "another-long-pass-1");
    await page.click("#btn-password");
    await saidNextTo(page, "#pw-said", "#btn-password", /password/i, `${at}, a wrong current password`);
    await page.fill("#nu-name", "someone");
    await page.fill("#nu-password", "short");
    await page.click("#btn-add-user");
    await saidNextTo(page, "#nu-said", "#btn-add-user", /characters|password/i, `${at}, a too-short password for a new account`);
    await page.fill("#audit-patient", "twelve");
    await page.click("#btn-audit");
    await saidNextTo(page, "#audit-said", "#btn-audit", /is a number/, `${at}, an audit filter that is not a number`);
    await page.fill("#audit-patient", "");
    // A server that does not answer answers nothing: with only the audit
    // refused, any other request's answer (the station list's poll every
    // 3 s) rightly clears the notice, which CI runs under load did between
    // a wait and a read, and once before the wait's first look.
    await page.route("**/api/**", (r) => r.abort("connectionrefused"));
    await page.click("#btn-audit");
    const { top } = await (await page.waitForFunction(() => {
      const n = document.querySelector("#notice");
      // An object: a top of 0 is falsy, and the wait would go on.
      return !n.hidden && n.textContent.includes("does not answer") ? { top: n.getBoundingClientRect().top } : null;
    })).jsonValue();
    check(top >= 0 && top < SIZES[width] / 2,
      `${at} a server that does not answer is said at the top of the view (${Math.round(top)} px down)`);
    await page.unroute("**/api/**");
    await page.click("#btn-audit");
    await page.waitForSelector("#notice", { state: "hidden" });
    await fitsWidth(page, `${at} in the account view`);
    await accessible(page, `the account view ${at}`);
    await shot(page, `w${width}-3-account`, `the account view at ${width} px: tokens, accounts, the audit log, each form's message under it`);
    check(errors.length === 0, `${at} no script errors in the page${errors.length ? `: ${errors.join("; ")}` : ""}`);
  } catch (e) {
    await page.screenshot({ path: join(shots, `w${width}-failure.png`), fullPage: true }).catch(() => {});
    console.error(`[browser] server output:\n${server.log().slice(-3000)}`);
    throw e;
  } finally {
    await context.close();
    server.proc.kill("SIGINT");
    await new Promise((r) => setTimeout(r, 300));
    rmSync(work, { recursive: true, force: true });
  }
}

let browser;
try {
  browser = await launchBrowser();
  for (const width of widths.length ? widths : [390, 768, 1024, 1440]) {
    step(`== the walk at ${width}×${SIZES[width]}`);
    await walk(browser, width);
  }
  console.log(`\n[browser] all checks passed at every width; screenshots in ${shots}:`);
  for (const s of shotNames) console.log(`  ${s}`);
} catch (e) {
  await failed(e);
} finally {
  if (browser) await browser.close();
}
