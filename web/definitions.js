// What the server defines and the dashboard must not copy: the joint
// samples' flag bits, the streams a session stores, the vocabularies, the
// trust limits — from GET /api/definitions (server/src/api/mod.rs), loaded
// once after the login, before the live feed is read.

import { fill, h } from "./dom.js";

export const defs = { joint_flags: null, streams: [], sides: [], sexes: [], movements: [], methods: [], algorithms: [] };

export async function loadDefinitions(getJson) {
  Object.assign(defs, await getJson("/api/definitions"));
}

/// A joint sample the method stands by.
export const isTrusted = (flags) => !(flags & defs.joint_flags.untrusted);
/// A joint sample measured from a reference pose.
export const isReferenced = (flags) => !!(flags & defs.joint_flags.referenced);

/// A select's options from one of the server's vocabularies (its
/// `definitions` list), each shown by `text(value)`; the choice made is
/// kept when it is still one of them.
export function fillOptions(select, values, text) {
  const keep = select.value;
  fill(select, values.map((v) => h("option", { value: v }, text(v))));
  if (values.includes(keep)) select.value = keep;
}
