// Two stations of one server at once: `gonio serve --simulate 2` with two
// treatment rooms, a browser in each, each calibrating and recording its
// own patient at the same time; then both sessions are checked: their own
// station, patient and data, recorded in parallel. Screenshots:
// stations-1-room1.png, stations-2-room2.png.
//
//   GONIO_BIN=target/debug/gonio node tests/browser/stations.mjs
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { accessible, check, failed, launchBrowser, shot, shotNames, shots, startServer, step } from "./lib.mjs";

const work = mkdtempSync(join(tmpdir(), "gonio-stations-"));
const srv = await startServer(work, ["2", "--station", "Room 1", "--station", "Room 2"]);
let browser;
const errors = [];
try {
  browser = await launchBrowser();
  const open = async () => {
    const context = await browser.newContext({ viewport: { width: 1280, height: 900 } });
    const page = await context.newPage();
    page.on("pageerror", (e) => errors.push(String(e)));
    return page;
  };
  const a = await open();
  await a.goto(`${srv.base}/#setup=${srv.setupSecret()}`);
  await a.waitForSelector("#gate:not([hidden])");
  await a.fill("#gate-user", "admin");
  await a.fill("#gate-password", "clinic-admin-pass-1");
  await a.click("#gate-submit");
  await a.waitForSelector("#gate", { state: "hidden" });
  const b = await open();
  await b.goto(srv.base);
  await b.waitForSelector("#gate:not([hidden])");
  await b.fill("#gate-user", "admin");
  await b.fill("#gate-password", "clinic-admin-pass-1");
  await b.click("#gate-submit");
  await b.waitForSelector("#gate", { state: "hidden" });

  // Each browser picks its room in the header.
  await a.waitForSelector("#station-pick:not([hidden])");
  const names = await a.$$eval("#station option", (o) => o.map((x) => x.textContent));
  check(names.length === 2 && names[0] === "Room 1" && names[1] === "Room 2", `the header lists the server's stations: ${names.join(", ")}`);
  await b.waitForSelector("#station-pick:not([hidden])");
  await b.selectOption("#station", "2");
  // Each room's table lists that room's devices: the server's own list
  // of each station's ports (a table showing the other room's boards,
  // even streaming, is wrong).
  const rooms = [[a, "Room 1", 1], [b, "Room 2", 2]];
  const ports = {};
  for (const [p, room, id] of rooms) {
    const own = (await p.evaluate(async (id) => (await (await fetch(`/api/stations/${id}/devices`)).json()), id));
    ports[id] = own.devices.map((d) => d.port);
    check(ports[id].length === 3, `${room}: the server lists its three devices (${ports[id].join(", ")})`);
    await p.waitForFunction((own) => {
      const rows = [...document.querySelectorAll("#devices tr")].filter((r) => r.textContent.includes("streaming"));
      const shown = [...document.querySelectorAll("#devices td[title]")].map((t) => t.title);
      return rows.length === 3 && shown.length === 3 && shown.every((t) => own.includes(t));
    }, ports[id], { timeout: 20000 });
    check(true, `${room}: its own three devices stream`);
  }
  check(ports[1].every((p) => !ports[2].includes(p)), `each room has its own boards (${ports[1][0]} / ${ports[2][0]})`);
  // And it stays so: a late answer about the room left does not replace them.
  await b.waitForTimeout(1500);
  const shownB = await b.$$eval("#devices td[title]", (t) => t.map((x) => x.title));
  check(shownB.length === 3 && shownB.every((t) => ports[2].includes(t)), `Room 2's page still shows Room 2's boards (${shownB.join(", ")})`);

  // Both reference poses at once, then a patient each, then both record.
  await Promise.all(rooms.map(async ([p]) => {
    await p.selectOption("#reference-seconds", "10");
    await p.click("#btn-reference");
  }));
  for (const [p, room] of rooms) {
    await p.waitForFunction(() => document.querySelector("#reference-state").textContent.startsWith("Reference pose: set"), null, { timeout: 30000 });
    check(true, `${room}: the reference pose is set`);
    await p.fill("#new-patient", `Patient in ${room}`);
    await p.click("#btn-add-patient");
    await p.waitForFunction((n) => document.querySelector("#patient").selectedOptions[0].textContent === n, `Patient in ${room}`);
  }
  for (const [p] of rooms) await p.click("#btn-start");
  for (const [p, room] of rooms) {
    await p.waitForSelector("#rec:not([hidden])", { timeout: 10000 });
    check(true, `${room}: recording`);
  }
  // Each sees that the other room records.
  await a.waitForFunction(() => [...document.querySelectorAll("#station option")].some((o) => o.value === "2" && o.textContent.includes("recording")),
    null, { timeout: 10000 });
  check(true, "Room 1's header shows Room 2 recording");
  await a.waitForTimeout(6000);
  await shot(a, "stations-1-room1", "two stations of one server: Room 1 recording its patient while Room 2 records another (the header's menu says so)");
  await shot(b, "stations-2-room2", "Room 2's browser, recording its own patient at the same time");
  await accessible(a, "the live view with the station menu");
  const saved = [];
  for (const [p, room] of rooms) {
    await p.click("#btn-stop");
    const said = await (await p.waitForFunction(() => /^Session \d+ saved/.test(document.querySelector("#start-said").textContent) &&
      document.querySelector("#start-said").textContent, null, { timeout: 15000 })).jsonValue();
    saved.push([room, Number(said.match(/^Session (\d+)/)[1])]);
  }

  // Both sessions: their own station, patient and data.
  const found = await a.evaluate(async (ids) => {
    const out = [];
    for (const [room, id] of ids) {
      const s = await (await fetch(`/api/sessions/${id}`)).json();
      const p = await (await fetch(`/api/patients/${s.patient_id}`)).json();
      const sum = await (await fetch(`/api/sessions/${id}/summary`)).json();
      out.push({ room, id, station: s.station, patient: p.name, joints: sum.joint.t.length, from: sum.joint.t[0], to: sum.joint.t.at(-1) });
    }
    return out;
  }, saved);
  for (const f of found) {
    check(f.station === f.room && f.patient === `Patient in ${f.room}` && f.joints > 500,
      `session ${f.id}: recorded at ${f.station}, of ${f.patient}, ${f.joints} joint angles`);
  }
  check(found[0].id !== found[1].id, "two sessions, one per room");
  check(errors.length === 0, `no script errors in either page${errors.length ? `: ${errors.join("; ")}` : ""}`);
  console.log(`\n[browser] all checks passed; screenshots in ${shots}:`);
  for (const s of shotNames) console.log(`  ${s}`);
} catch (e) {
  await failed(e, { log: srv.log() });
} finally {
  if (browser) await browser.close();
  srv.proc.kill("SIGINT");
  await new Promise((r) => setTimeout(r, 500));
  rmSync(work, { recursive: true, force: true });
}
