// Building the page's elements. Text always goes in as text (a Text node or
// textContent), never parsed as markup: a patient called "<b>Rossi</b>" is
// shown as typed, and no template has to remember to escape anything.

/// `h("td", {class: "sub", dataset: {open: 3}, title: "…"}, child, …)`: an
/// element with its properties (or attributes, for names the element has
/// no property for, such as `aria-label`), and its children — elements,
/// strings or numbers (as text), arrays of them; null and false are left out.
export function h(tag, props = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (v == null || v === false) continue;
    if (k === "class") el.className = v;
    else if (k === "dataset") for (const [dk, dv] of Object.entries(v)) el.dataset[dk] = String(dv);
    else if (k in el && !k.includes("-")) el[k] = v;
    else el.setAttribute(k, v === true ? "" : String(v));
  }
  el.append(...nodes(children));
  return el;
}

/// Replaces an element's children with these (as `h` takes them).
export function fill(parent, ...children) {
  parent.replaceChildren(...nodes(children));
}

/// A table body's single row saying there is nothing (e.g. "No sessions yet.").
export function emptyRow(columns, text) {
  return h("tr", {}, h("td", { colSpan: columns, class: "sub" }, text));
}

function nodes(children) {
  return children.flat(Infinity).filter((c) => c != null && c !== false).map((c) => (c instanceof Node ? c : String(c)));
}

/// The page's element of this id.
export const $ = (id) => document.getElementById(id);
