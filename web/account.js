// The account view: the password and API tokens of whoever is logged in;
// for admins the accounts and the audit log. Each form's outcome is said on
// the line under it.
import { $, emptyRow, fill, h } from "./dom.js";
import { call, getJson, post, say } from "./api.js";
import { localTime } from "./words.js";

const day = (unix) => (unix ? new Date(unix * 1000).toLocaleDateString([], { dateStyle: "medium" }) : "never");

/// The tokens of whoever is logged in.
export async function loadTokens() {
  const v = await getJson("/api/tokens");
  const rows = v.items.map((t) => h("tr", {}, h("td", {}, t.name), h("td", {}, localTime(t.created_at, false)), h("td", {}, day(t.expires_at)),
    h("td", {}, t.last_used_at ? localTime(t.last_used_at) : "–"), h("td", {}, h("button", { dataset: { revoke: t.id }, "aria-label": `Revoke the token ${t.name}` }, "Revoke"))));
  fill($("tokens"), rows.length ? rows : emptyRow(5, "No tokens."));
}
$("btn-token").onclick = async () => {
  const name = $("token-name").value.trim();
  if (!name) { say("token-said", "Give the token a name (what it is for) first.", true); return; }
  const t = await post("/api/tokens", { name }, "token-said");
  say("token-said", `Token “${name}” created.`);
  $("token-secret").textContent = t.token;
  $("token-new").hidden = false;
  $("token-name").value = "";
  loadTokens();
};
$("tokens").onclick = async (e) => {
  if (!e.target.dataset.revoke) return;
  await call("DELETE", `/api/tokens/${e.target.dataset.revoke}`, undefined, "token-said");
  say("token-said", "Token revoked: scripts using it are refused from now on.");
  loadTokens();
};
$("btn-password").onclick = async () => {
  if ($("pw-new").value.length < 10) { say("pw-said", "The new password needs at least 10 characters.", true); return; }
  await call("PUT", "/api/me/password", { current: $("pw-current").value, new: $("pw-new").value }, "pw-said");
  $("pw-current").value = $("pw-new").value = "";
  say("pw-said", "Password changed; your other logins have ended.");
};

/// Every account (admins only).
export async function loadUsers() {
  const v = await getJson("/api/users");
  fill($("users"), v.items.map((u) => h("tr", {}, h("td", {}, u.username), h("td", {}, u.role), h("td", {}, u.disabled ? "disabled" : "active"),
    h("td", {}, localTime(u.created_at, false)),
    h("td", {}, h("button", { dataset: { user: u.id, disable: !u.disabled } }, u.disabled ? "Enable" : "Disable"), " ",
      h("button", { dataset: { unlock: u.id }, title: "Let every computer that had to wait after wrong passwords try this account again now" }, "Unlock")))));
}
$("users").onclick = async (e) => {
  const unlock = e.target.dataset.unlock;
  if (unlock) {
    const v = await post(`/api/users/${unlock}/unlock`, {}, "nu-said");
    say("nu-said", v.addresses ? `Unlocked: ${v.addresses} computer(s) may try again now.` : "Nothing was waiting for this account.");
    return;
  }
  const id = e.target.dataset.user;
  if (!id) return;
  await call("PUT", `/api/users/${id}`, { disabled: e.target.dataset.disable === "true" }, "nu-said");
  say("nu-said", "");
  loadUsers();
};
$("btn-add-user").onclick = async () => {
  const username = $("nu-name").value.trim();
  if (!username) { say("nu-said", "Type the new account's username first.", true); return; }
  const u = await post("/api/users", { username, password: $("nu-password").value, role: $("nu-role").value }, "nu-said");
  $("nu-name").value = $("nu-password").value = "";
  say("nu-said", `Account ${u.username} (${u.role}) created.`);
  loadUsers();
};

/// The latest 100 entries of the audit log, of one patient or of all.
export async function loadAudit() {
  const pid = $("audit-patient").value.trim();
  if (pid && !/^\d+$/.test(pid)) { say("audit-said", "A patient id is a number (see the sessions list).", true); return; }
  const v = await call("GET", `/api/audit?limit=100${pid ? `&patient_id=${pid}` : ""}`, undefined, "audit-said");
  say("audit-said", "");
  fill($("audit"), v.items.map((a) => h("tr", {},
    [localTime(a.at), a.username, a.action, a.patient_id ?? "–", a.session_id ?? "–", a.detail].map((c) => h("td", {}, c)))));
}
$("btn-audit").onclick = loadAudit;
