// Every request the dashboard makes goes through `call`: a refusal is shown
// where it belongs (the line under the form it concerns, `saidAt`, or the
// live view's message line, or the notice at the top of any other view), a
// server that does not answer is said so at the top, a 401 brings the login
// back. The errors are thrown on as `HttpError`, which the page does not
// report as uncaught: they have been shown.
import { $ } from "./dom.js";

/// What the page around the requests provides (web/app.js sets them): the
/// login to show when it ended, and whether the live view is the one shown.
export const hooks = { loggedOut: (_why) => {}, inLiveView: () => true };

/// The station this page drives: a server may have several (treatment
/// rooms, GET /api/stations), each with its own devices, calibration, live
/// feed and recording. Chosen in the header (web/app.js).
export const station = { id: 1, name: "" };
/// A path of the chosen station's API (`/devices` → `/api/stations/2/devices`).
export const at = (path) => `/api/stations/${station.id}${path}`;

export class HttpError extends Error {
  constructor(status, message) { super(message); this.status = status; }
}

/// The live view's message line (the calibration box), for what concerns
/// the live view as a whole.
export function showMessage(text, bad = false) {
  $("message").textContent = text;
  $("message").classList.toggle("bad", bad);
}

/// What concerns no one form and must be seen in any view (the server not
/// answering; an error of an action outside the live view that has no line
/// of its own); cleared by the next request that gets an answer.
export function showNotice(text) {
  $("notice").textContent = text;
  $("notice").hidden = !text;
}

/// What a form's action did, on the line under it: an error in red, and
/// gone (or replaced) once the action succeeds.
export function say(id, text, bad = false) {
  $(id).textContent = text;
  $(id).classList.toggle("bad", bad);
}

/// A request; a refusal is shown at `saidAt` (the id of the line under the
/// form it concerns) or, without one, in the view's message line.
export async function call(method, path, body, saidAt) {
  let r;
  try {
    r = await fetch(path, {
      method, headers: { "content-type": "application/json" }, body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch {
    showNotice("The Gonio server does not answer: check that it is running on this computer (the recording, if any, goes on there).");
    throw new HttpError(0, "no answer");
  }
  const v = await r.json().catch(() => ({}));
  if (!$("notice").hidden) showNotice("");
  if (r.status === 401) { hooks.loggedOut("Your login has ended; log in again."); throw new HttpError(401, v.error); }
  if (!r.ok) {
    const why = v.error || `the server refused (${r.status})`;
    if (saidAt) say(saidAt, why, true);
    else if (hooks.inLiveView()) showMessage(why, true);
    else showNotice(why);
    throw new HttpError(r.status, why);
  }
  return v;
}

export const post = (path, body, saidAt) => call("POST", path, body || {}, saidAt);
export const getJson = (path) => call("GET", path);

// An error a request met is shown where it happened (above); a handler
// that does not catch it has nothing more to do, and the page no longer
// reports it as an uncaught error.
window.addEventListener("unhandledrejection", (e) => { if (e.reason instanceof HttpError) e.preventDefault(); });
