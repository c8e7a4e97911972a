// The dashboard's views, each with its own address, so that a tablet shows
// what a recording needs on one screen and a link or a reload lands where
// it was:
//
//   #/live           readout, plots, patient and session, calibration, devices
//   #/records        the sessions list (and the chosen patient's progress)
//   #/sessions/40    … with session 40 open
//   #/patients/12    … with patient 12's progress
//   #/account        password and API tokens; accounts and audit log for admins
//
// Elements say which view they belong to with `data-view`; only the current
// view's are shown (a class, not `hidden`, which the elements keep for their
// own state: a closed session, a non-admin's administration). Any other
// address (none, or the first-run `#setup=…` link) is the live view.

export const VIEWS = ["live", "records", "account"];

/// `{view, session?, patient?}` of an address.
export function parseRoute(hash) {
  const m = /^#\/(live|records|account|sessions|patients)(?:\/(\d+))?$/.exec(hash || "");
  if (!m) return { view: "live" };
  const id = m[2] ? Number(m[2]) : null;
  if (m[1] === "sessions") return id ? { view: "records", session: id } : { view: "records" };
  if (m[1] === "patients") return id ? { view: "records", patient: id } : { view: "records" };
  return { view: m[1] };
}

/// Shows the address' view now and on every change, then calls `onRoute`.
export function startRouter(onRoute) {
  const apply = () => {
    const route = parseRoute(location.hash);
    for (const el of document.querySelectorAll("[data-view]")) {
      el.classList.toggle("off-view", el.dataset.view !== route.view);
    }
    for (const a of document.querySelectorAll("nav [data-nav]")) {
      if (a.dataset.nav === route.view) a.setAttribute("aria-current", "page");
      else a.removeAttribute("aria-current");
    }
    onRoute(route);
  };
  window.addEventListener("hashchange", apply);
  apply();
}

/// Goes to an address (a no-op when already there).
export function go(hash) {
  if (location.hash !== hash) location.hash = hash;
}

/// On a phone a table becomes a list of cards (web/style.css); each cell
/// then says which column it is, from the table's own header — kept as the
/// rows are rebuilt. Each table body is watched for its rows alone: the
/// whole page would wake the labelling on every live angle's text.
export function labelTableCells(root = document.querySelector("main")) {
  for (const table of root.querySelectorAll("table")) {
    const heads = [...table.querySelectorAll("thead th")].map((th) => th.textContent.trim());
    const body = table.tBodies[0];
    if (!body || !heads.some(Boolean)) continue;
    const label = () => {
      for (const tr of body.rows) {
        [...tr.cells].forEach((td, i) => {
          if (heads[i] && td.dataset.label !== heads[i]) td.dataset.label = heads[i];
        });
      }
    };
    new MutationObserver(label).observe(body, { childList: true });
    label();
  }
}
